"""``python -m voicereward.cli``."""

from voicereward.cli.main import main

if __name__ == "__main__":
    main()
