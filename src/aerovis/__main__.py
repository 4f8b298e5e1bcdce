"""`python -m aerovis` runs the command line."""

from aerovis.cli.app import main

main()
