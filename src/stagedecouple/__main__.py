"""``python -m stagedecouple``: the same command line as the ``stagedecouple`` script."""

from stagedecouple.cli import main

if __name__ == "__main__":
    main()
