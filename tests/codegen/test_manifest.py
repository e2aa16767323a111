"""The manifest dataclass: the committed manifest round-trips byte for byte, every reader's view
agrees with the model, and a malformed manifest is refused naming the file and the field."""
from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from codegen.manifest import MANIFEST, ComponentManifest, FieldEntry, Manifest, ManifestError
from mbd.compiler import component_interface
from mbd.errors import CodegenError
from models.cruise_control import cruise_controller

ROOT = Path(__file__).resolve().parents[2]
ADAS = ROOT / "generated_c" / "adas"


def _committed() -> tuple[str, dict]:
    text = (ADAS / MANIFEST).read_text(encoding="ascii")
    return text, json.loads(text)


def test_the_committed_manifest_round_trips_byte_for_byte():
    # the committed file was written from plain dicts before the dataclass existed
    text, data = _committed()
    m = Manifest.read(ADAS)
    assert m.to_json() == text
    assert m.to_dict() == data
    assert Manifest.from_json(text) == m


def test_the_readers_view_matches_the_model():
    m = Manifest.read(ADAS)
    comp = m.component("cruise_ctrl")
    assert isinstance(comp, ComponentManifest) and m.component("nope") is None
    interface = component_interface(cruise_controller(), "fixed")
    assert [(f.name, f.type) for f in comp.inputs] == [(s.name, s.type.name) for s in interface.inports]
    assert [(f.name, f.type) for f in comp.outputs] == [(s.name, s.type.name) for s in interface.outports]
    assert [(f.name, f.type) for f in comp.calibrations] == [(p.name, p.type.name) for p in interface.calibrations]
    assert all(f.role == "state" for f in comp.states) and len(comp.states) == len(interface.program.states)
    assert comp.fields("inputs") == comp.inputs
    # every file of the folder but the manifest itself, with its size
    on_disk = {p.name: p.stat().st_size for p in ADAS.iterdir() if p.name != MANIFEST}
    assert {n: f.bytes for n, f in m.files.items()} == on_disk
    assert [r.function for r in comp.rates] == ["cruise_ctrl_step_10ms"] and comp.rates[0].period == 0.01
    assert m.schedule[0].calls == ("cruise_ctrl_step_10ms",)


def test_a_state_without_role_is_read_and_left_to_the_interface_check():
    """A version-1 manifest has no roles: reading it must not guess one (sil.build reports it)."""
    _, data = _committed()
    data["components"][0]["states"][0].pop("role")
    m = Manifest.from_dict(data)
    assert m.components[0].states[0].role is None
    assert "role" not in m.to_dict()["components"][0]["states"][0]


def test_non_finite_numbers_stay_strings():
    _, data = _committed()
    data["components"][0]["calibrations"][0]["value"] = "inf"
    m = Manifest.from_dict(data)
    assert m.components[0].calibrations[0].value == "inf"
    assert json.loads(m.to_json())["components"][0]["calibrations"][0]["value"] == "inf"


def _edited(edit) -> dict:
    _, data = _committed()
    data = copy.deepcopy(data)
    edit(data)
    return data


@pytest.mark.parametrize("edit, field, words", [
    (lambda d: d.pop("ecu"), "ecu", "missing"),
    (lambda d: d.update(manifest_version="2"), "manifest_version", "must be int, not str '2'"),
    (lambda d: d.update(manifest_version=True), "manifest_version", "must be int, not bool True"),
    (lambda d: d["components"][0]["inputs"][1].update(ctype=16), "components[0].inputs[1].ctype",
     "must be str, not int 16"),
    (lambda d: d["components"][0]["inputs"][0].pop("c_name"), "components[0].inputs[0].c_name", "missing"),
    (lambda d: d["components"][0].update(rates={}), "components[0].rates", "must be list, not dict {}"),
    (lambda d: d["components"][0]["rates"][0].update(period_ticks=1.5), "components[0].rates[0].period_ticks",
     "must be int, not float 1.5"),
    (lambda d: d["components"][0]["files"].append(3), "components[0].files[2]", "must be a string, not int"),
    (lambda d: d["files"]["adas.c"].pop("sha256"), "files.adas.c.sha256", "missing"),
    (lambda d: d["components"].__setitem__(0, "cruise_ctrl"), "components[0]", "must be an object, not str"),
    (lambda d: d["components"][0]["requirements"].update({"cruise_ctrl": "CC-SYS-001"}),
     "components[0].requirements.cruise_ctrl", "must be list, not str 'CC-SYS-001'"),
])
def test_a_malformed_manifest_is_refused_naming_file_and_field(tmp_path, edit, field, words):
    path = tmp_path / MANIFEST
    path.write_text(json.dumps(_edited(edit)))
    with pytest.raises(ManifestError) as info:
        Manifest.read(tmp_path)
    e = info.value
    assert isinstance(e, CodegenError) and isinstance(e, ValueError)
    assert e.file == path and e.field == field
    assert str(e) == f"{path}: {field}: {words}"


def test_text_that_is_not_json_is_refused_naming_the_file(tmp_path):
    (tmp_path / MANIFEST).write_text("{not json")
    with pytest.raises(ManifestError, match=rf"^{tmp_path / MANIFEST}: not valid JSON: ") as info:
        Manifest.read(tmp_path)
    assert info.value.file == tmp_path / MANIFEST
    with pytest.raises(ManifestError, match="cannot be read"):
        Manifest.read(tmp_path / "nowhere")


def test_a_field_entry_writes_the_keys_of_its_section():
    f = FieldEntry("pi/kp", "pi_kp", "uint16_t", "ufix16_En16", 16, None, "(uint16_t)32768u", 0.5, None)
    assert set(f.to_dict()) == {"name", "c_name", "ctype", "type", "frac", "unit"}
    assert f.to_dict(init=True, value=True) == {"name": "pi/kp", "c_name": "pi_kp", "ctype": "uint16_t",
                                                "type": "ufix16_En16", "frac": 16, "unit": None,
                                                "init": "(uint16_t)32768u", "value": 0.5}
    with pytest.raises(ManifestError, match="no struct section 'input'"):
        Manifest.read(ADAS).components[0].fields("input")


def test_a_number_field_holding_other_text_is_refused(tmp_path):
    """Review of issue 10: ``period: "abc"`` loaded, and failed later in a float() far away."""
    data = json.loads((ADAS / "manifest.json").read_text())
    data["base_rate"] = "fast"
    bad = tmp_path / "manifest.json"
    bad.write_text(json.dumps(data))
    with pytest.raises(ManifestError, match="base_rate"):
        Manifest.read(tmp_path)
