"""Provenance in the bag: the resolved config, its digest, the commit and seeds; analysis reads its constants from it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from snake_analysis.report import analyze_folder
from snake_analysis.synth import SyntheticTrial, demo_trial, write_trial
from snake_analysis.trial import load_trial
from snake_core.config import config_dir, load_config
from snake_core.provenance import (
    CONFIG_SHA256,
    CONFIG_YAML,
    GIT_DESCRIBE,
    ProvenanceError,
    config_from_yaml,
    provenance,
    recorded_config,
    seeds_of,
    sha256,
)

CURRENT = np.array([0.2, -0.5, 0.3, 0.1, 0.0, -0.2, 0.4, 0.1, 0.3, 1.5])


@pytest.fixture(scope="module")
def overlay_config(tmp_path_factory: pytest.TempPathFactory) -> object:
    over = tmp_path_factory.mktemp("overlay") / "lab.yaml"
    over.write_text("motors:\n  torque_constant: 2.5\n  supply_voltage: 12 V\nrobot:\n  wheels:\n    diameter: 90 mm\n")
    return load_config(overlays=[over])


def test_an_prov_record_holds_config_digest_commit_versions_and_seeds(overlay_config: object) -> None:
    cfg = overlay_config
    meta = provenance(cfg, config_dir(), {"trial": 7, "twin": 7})  # type: ignore[arg-type]
    assert all(isinstance(v, str) for v in meta.values())
    assert meta[CONFIG_SHA256] == sha256(meta[CONFIG_YAML])
    assert meta["config_digest"] == cfg.digest()  # type: ignore[attr-defined]
    assert meta[GIT_DESCRIBE] != "" and meta["git_dirty"] in ("true", "false")
    versions = json.loads(meta["package_versions"])
    assert versions["numpy"] == np.__version__ and "python" in versions
    assert seeds_of(meta) == {"trial": 7, "twin": 7}
    # the recorded YAML is the whole config: it loads back to the same values
    back = recorded_config(meta)
    assert back.digest() == cfg.digest()  # type: ignore[attr-defined]
    assert back.motors.torque_constant == 2.5 and back.robot.wheels.radius == pytest.approx(0.045)


def test_an_prov_tampered_or_partial_yaml_is_refused(overlay_config: object) -> None:
    meta = provenance(overlay_config, None, {"trial": 0})  # type: ignore[arg-type]
    bad = dict(meta, **{CONFIG_YAML: meta[CONFIG_YAML].replace("2.5", "3.5")})
    with pytest.raises(ProvenanceError, match="does not match"):
        recorded_config(bad)
    with pytest.raises(ProvenanceError, match="before provenance"):
        recorded_config({})
    with pytest.raises(ProvenanceError, match="lacks the section"):
        config_from_yaml("motors: {}\n")


def test_an_prov_overlay_k_tau_is_used_not_the_shipped_one(tmp_path: Path, overlay_config: object) -> None:
    shipped = load_config()
    assert shipped.motors.torque_constant != 2.5  # the test means something only if the overlay differs
    meta = provenance(overlay_config, None, {"trial": 3})  # type: ignore[arg-type]
    spec = SyntheticTrial(duration=2.0, seed=3, current=lambda t: CURRENT, voltage=lambda t: np.full(10, np.nan))
    spec.custom_data = meta
    a = load_trial(write_trial(tmp_path / "with", spec))
    m = a.metrics
    assert m.constants_from == "bag" and m.torque_constant == 2.5
    assert m.max_torque == pytest.approx(2.5 * np.abs(CURRENT[:9]).max())
    # supply voltage where never read comes from the overlay too (12 V, not the shipped 14 V)
    assert m.energy == pytest.approx(np.abs(CURRENT).sum() * 12.0 * a.frames.n * a.frames.dt, rel=1e-9)
    assert a.constants is not None and a.constants.wheel_radius == pytest.approx(0.045)
    assert "before provenance" not in m.notes
    # the same bag without provenance: the shipped config, and a warning
    old = SyntheticTrial(duration=2.0, seed=3, current=lambda t: CURRENT)
    o = load_trial(write_trial(tmp_path / "without", old)).metrics
    assert o.constants_from == "shipped config" and "recorded before provenance" in o.notes
    assert o.max_torque == pytest.approx(shipped.motors.torque_constant * np.abs(CURRENT[:9]).max())


def test_an_prov_report_shows_commit_digest_seeds_and_warns_for_old_bags(
    tmp_path: Path, overlay_config: object
) -> None:
    meta = provenance(overlay_config, None, {"trial": 1})  # type: ignore[arg-type]
    spec = demo_trial("P+HC", "i", 1, duration=2.0)
    spec.custom_data = meta
    write_trial(tmp_path / "trials", spec)
    write_trial(tmp_path / "trials", demo_trial("P+HC", "i", 2, duration=2.0))  # an old bag
    report = analyze_folder(tmp_path / "trials", tmp_path / "out", pictures=False, formats=("png",))
    md = (tmp_path / "out" / "report.md").read_text()
    assert meta[GIT_DESCRIBE] in md and meta["config_digest"] in md and '{"trial": 1}' in md
    assert "read from the config recorded in each bag for 1 of 2 trials" in md
    assert "WARNING: 1 trial(s) were recorded before bags carried their config" in md
    assert "P+HC_i_s0002" in md.split("WARNING")[1].split("\n")[0]
    html = (tmp_path / "out" / "report.html").read_text()
    assert "class='warn'" in html and meta["config_digest"] in html
    assert {t.constants_from for t in report.trials} == {"bag", "shipped config"}


def test_an_prov_twin_trial_recorded_with_an_overlay_is_analysed_with_its_k_tau(
    tmp_path: Path, overlay_config: object
) -> None:
    """The whole path: the engine's bag metadata carries the overlay's config, the analysis uses its k_tau."""
    from snake_bringup.engine import bag_metadata, trial_id
    from snake_bringup.inprocess import TrialSpec, run_trial

    ident = trial_id("P+BC(A)", "i", 0)
    assert ident.folder == "p-bc-a_i_s0000" and ident.name == "P+BC(A)_i_s0000"
    meta = bag_metadata(ident, overlay_config, hardware="sim", runner="in-process")  # type: ignore[arg-type]
    assert meta[CONFIG_SHA256] == sha256(meta[CONFIG_YAML]) and seeds_of(meta) == {"trial": 0}
    run_trial(TrialSpec("P+BC(A)", "i", 0, tmp_path, max_duration=1.5), overlay_config)  # type: ignore[arg-type]
    trial = tmp_path / "p-bc-a_i_s0000"  # a folder name a shell needs no quotes for ...
    assert json.loads((trial / "result.json").read_text())["trial_id"] == "P+BC(A)_i_s0000"  # ... the paper's name
    a = load_trial(trial)
    assert a.metrics.constants_from == "bag" and a.metrics.torque_constant == 2.5
    assert a.metrics.controller == "P+BC(A)" and a.metrics.git_describe == meta[GIT_DESCRIBE]
    peak = float(np.nanmax(np.abs(a.frames.current[:, :9])))
    assert peak > 0 and a.metrics.max_torque == pytest.approx(2.5 * peak)


def test_an_prov_libyaml_and_pyyaml_write_the_same_config_text(overlay_config: object) -> None:
    """The digest is of config_yaml's text: the C emitter it uses must write what PyYAML's would."""
    import yaml

    from snake_bringup.recording.qos import SAFE_DUMPER, dump_profiles
    from snake_bringup.recording.qos import QosProfile as Qos
    from snake_core.provenance import _tagged, config_yaml

    for config in (load_config(), overlay_config):
        text = config_yaml(config)  # type: ignore[arg-type]
        assert text == yaml.safe_dump(_tagged(config), sort_keys=True, default_flow_style=None, width=120)  # type: ignore[arg-type]
    profiles = [Qos(history="keep_last", depth=1000, reliability="reliable", durability="transient_local")]
    plain = yaml.safe_dump([p.to_dict() for p in profiles], default_flow_style=False, sort_keys=False).strip()
    assert dump_profiles(profiles) == plain
    assert SAFE_DUMPER is getattr(yaml, "CSafeDumper", yaml.SafeDumper)
