"""Run Volumina's command line with the bpy module in plain Python:
``python tools/cli.py render --sample ct-head --out head.png`` (see ``--help``)."""
import signal

# Ctrl-C while Blender starts waits until Volumina can answer it: blocked before anything is
# imported (bpy replaces Python's SIGINT handler with one that ignores it, and an interrupt
# inside the add-on's registration would leave half an add-on), delivered once both are in.
signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})

import os  # noqa: E402
import sys  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main() -> int:
    import bpy  # noqa: F401 -- the Blender module: Volumina's command line runs inside it

    import volumina
    from volumina import cli
    volumina.register()
    return cli.main(sys.argv[1:])          # (it unblocks Ctrl-C once its handler is in)


if __name__ == "__main__":
    sys.exit(main())
