"""docs/api.md stays in step with the code: every setting and error code is documented."""

from __future__ import annotations

from pathlib import Path

from service.api.errors import ERROR_CODES
from service.settings import settings_table

DOC = Path(__file__).resolve().parents[2] / "docs" / "api.md"


def test_every_setting_is_documented_with_its_default():
    text = DOC.read_text()
    rows = {line.split("|")[1].strip().strip("`"): line for line in text.splitlines()
            if line.startswith("| `DIGITAL_EYE_")}
    for env, default, _ in settings_table():
        assert env in rows, f"{env} missing from docs/api.md"
        if default not in ("unset", "CPU count"):
            assert default in rows[env], f"{env}: default {default} not in {rows[env]!r}"


def test_every_error_code_is_documented_with_its_status():
    text = DOC.read_text()
    for code, (status, _) in ERROR_CODES.items():
        assert f"| {status} | `{code}` |" in text, f"{code} ({status}) missing from docs/api.md"
