"""Names a shell likes: file-system slugs of controller and case names (the paper's names stay in the data)."""

from __future__ import annotations

import re
import unicodedata

_GREEK = {"τ": "tau", "φ": "phi", "θ": "theta", "μ": "mu"}


def slug(text: str) -> str:
    """Lower-case ASCII letters, digits and single hyphens: 'P+BC(A)' -> 'p-bc-a', 'P+HC-τ' -> 'p-hc-tau'."""
    for greek, latin in _GREEK.items():
        text = text.replace(greek, f"-{latin}")
    ascii_text = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")
    out = re.sub(r"[^a-z0-9]+", "-", ascii_text.lower()).strip("-")
    return out or "x"


def trial_slug(controller: str, case: str, seed: int) -> str:
    """A trial's folder name: '<controller slug>_<case slug>_s<seed:04d>', e.g. 'p-bc-a_i_s0000'."""
    return f"{slug(controller)}_{slug(case)}_s{seed:04d}"
