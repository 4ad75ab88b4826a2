"""``python -m agvplan``: the ``agvplan`` command line."""

from agvplan.cli import main

if __name__ == "__main__":
    main()
