"""`python -m tscli ...`: the same command line as the `taskspace` console script."""

from tscli.cli.app import main

if __name__ == "__main__":
    main()
