"""``python -m collector``: the same command line as the ``collector`` script."""

import sys

import collector

if __name__ == "__main__":
    if getattr(collector, "__file__", None) is None:
        # ``-m`` put the working folder first on sys.path, and a folder named collector/ there
        # without an __init__.py (a clone's parent, say) became the package: none of it works
        print(
            f"collector: error: {collector.__path__[0]}/ is not the collector package but "
            "shadows it for 'python -m collector' (Python puts the working folder first); run "
            "the 'collector' command, or python -m from another folder",
            file=sys.stderr,
        )
        sys.exit(2)
    from collector.cli import main

    main()
