"""Run the voicereward CLI from a checkout: ``python cli.py --help``.

The click group lives in :mod:`voicereward.cli`; this file only makes the checkout runnable
without installing the package.
"""

from voicereward.cli import main

if __name__ == "__main__":
    main()
