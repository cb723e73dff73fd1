"""Run Volumina's command line with the bpy module in plain Python:
``python tools/cli.py render --sample ct-head --out head.png`` (see ``--help``)."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main() -> int:
    import bpy  # noqa: F401 -- the Blender module: Volumina's command line runs inside it

    import volumina
    from volumina import cli
    volumina.register()
    return cli.main(sys.argv[1:])


if __name__ == "__main__":
    sys.exit(main())
