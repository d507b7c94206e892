"""``python -m dpfdi`` runs the command-line tool."""

from dpfdi.cli import main

main()
