"""The ``motionzoo`` command line (filled in by the user-loop issue)."""
from __future__ import annotations

import argparse


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="motionzoo", description="Recurrent models of motion capture data.")
    parser.parse_args(argv)
    parser.print_help()
    return 0
