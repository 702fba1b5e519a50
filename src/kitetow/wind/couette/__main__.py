"""``python -m kitetow.wind.couette``: the generator's entry point (what ``mpirun`` runs)."""

from kitetow.wind.couette.launch import main

if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
