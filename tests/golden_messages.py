"""Golden error messages: the whole text a user is shown, compared word for word.

The corpus tests assert a fragment of each message (what must be said); this compares the rest as
well, so a message that loses its row number, names the wrong column or prints a garbled value
fails a test (issue 15: mutants that only change a message survived the fragment checks).

Paths of the test's temporary folders are replaced by ``<tmp>`` and ``<golden>``, and the memory
budget (a share of this machine's memory, ``workbench.resources``) by ``<budget>``, and numbers
of round-off size (|x| < 1e-12, printed in exponent form: an eigenvalue's real part of 5.3e-17
on one CPU is 5.6e-17 on another, as OpenBLAS picks other kernels) by ``<round-off>``; nothing
else is normalized but whitespace (argparse wraps usage lines to the terminal's width).

After a deliberate change of wording, regenerate the files and read the diff before committing::

    WORKBENCH_UPDATE_GOLDEN=1 .venv/bin/python -m pytest -p no:xdist \\
        tests/test_hostile_inputs.py tests/test_errors_corpus.py
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

UPDATE = os.environ.get("WORKBENCH_UPDATE_GOLDEN") == "1"


def normalize(text: str, *folders: Path) -> str:
    for folder, tag in zip(folders, ("<tmp>", "<golden>"), strict=False):
        for form in {str(folder), str(Path(folder).resolve())}:
            text = text.replace(form, tag)
    text = re.sub(r"[0-9.]+ [KMGTP]?i?B is available", "<budget> is available", text)
    text = re.sub(r"at most [0-9]{10,} bytes", "at most <budget> bytes", text)  # from the budget
    text = re.sub(r"-?[0-9]+(\.[0-9]+)?e-(1[3-9]|[2-9][0-9]|[0-9]{3})\b", "<round-off>", text)
    return " ".join(text.split())  # argparse wraps its usage to the terminal's width


def check_message(path: Path, name: str, text: str, *folders: Path) -> None:
    """Compare `text` with the golden message `name` of the JSON file `path`."""
    got = normalize(text, *folders)
    golden = json.loads(path.read_text()) if path.exists() else {}
    if UPDATE:
        if os.environ.get("PYTEST_XDIST_WORKER"):
            raise RuntimeError("regenerate golden messages without xdist (-p no:xdist)")
        golden[name] = got
        path.write_text(json.dumps(dict(sorted(golden.items())), indent=1, ensure_ascii=False)
                        + "\n")
        return
    assert name in golden, (f"no golden message for {name!r} in {path.name}: regenerate "
                            "(see tests/golden_messages.py)")
    assert got == golden[name], f"message changed:\n  got:    {got!r}\n  golden: {golden[name]!r}"
