"""docs/config.md is generated from the models and must be up to date."""

from pathlib import Path

from kitetow.config.reference import reference_markdown

DOC = Path(__file__).resolve().parents[2] / "docs" / "config.md"


def test_config_reference_is_up_to_date() -> None:
    assert DOC.read_text() == reference_markdown(), (
        "docs/config.md is stale: run `python -m kitetow.config.reference > docs/config.md`"
    )
