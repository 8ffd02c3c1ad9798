"""``python -m coopmap.cli``: the command line."""

from coopmap.cli import main

if __name__ == "__main__":
    main()
