"""``python -m benchkit``: the same command line as ``benchkit``."""

from benchkit.cli import app

if __name__ == "__main__":  # pragma: no cover
    app(prog_name="benchkit")
