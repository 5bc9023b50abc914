"""Launcher for a checkout: ``python cli.py ...`` runs the ``causalbench`` command."""
from causalbench_sar.cli import main

if __name__ == "__main__":
    main()
