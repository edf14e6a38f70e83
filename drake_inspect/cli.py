"""What the sims' command lines share."""

import argparse


class OneLineErrorParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are ValueErrors, so a CLI reports every input error alike.

    The sims catch ValueError and print one line on stderr with exit code 2,
    for a bad flag as for a bad scenario field.
    """

    def error(self, message: str):
        raise ValueError(message)
