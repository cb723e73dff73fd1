"""Run Volumina's command line with the bpy module in plain Python:
``python tools/cli.py render --sample ct-head --out head.png`` (see ``--help``)."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


def main() -> int:
    import bootstrap
    args = sys.argv[1:]
    if not args or args[0] in ("-h", "--help") and len(args) == 1:
        volumina = bootstrap.load_package()
        from volumina import cli  # noqa: E402 -- no Blender needed for help
        cli.build_parser().print_help()
        return 0
    import bpy  # noqa: F401 -- the Blender module; slow to import, so only when rendering
    volumina = bootstrap.load_package()
    volumina.register()
    from volumina import cli
    return cli.main(args)


if __name__ == "__main__":
    sys.exit(main())
