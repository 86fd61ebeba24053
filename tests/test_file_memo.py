"""The per-process memos of parsed files (machine/files.py read_toml) and of the transport fits
(fluids/transport.py) give what a fresh read gives: an edited file, or an edited valve file of a machine, is read
again even at the same size and within the same clock tick; every caller gets a copy of its own."""
from __future__ import annotations

from expander_sim.fluids.transport import transport_fit
from expander_sim.machine import load_machine
from expander_sim.machine.files import read_toml
from expander_sim.machine.locations import geometries_dir, valves_dir


def test_an_edited_toml_file_is_read_again_and_each_caller_owns_its_copy(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text("a = 1\n[t]\nb = [1, 2]\n")
    first = read_toml(p, "x")
    first["t"]["b"].append(3)  # a caller's change stays its own
    assert read_toml(p, "x") == {"a": 1, "t": {"b": [1, 2]}}
    p.write_text("a = 2\n[t]\nb = [1, 2]\n")  # the same size, at once
    assert read_toml(p, "x")["a"] == 2


def test_a_machine_is_loaded_again_when_one_of_its_valve_files_changes(tmp_path):
    valve = (valves_dir() / "solenoid.toml").read_text()
    mine_valve = tmp_path / "my_solenoid.toml"
    mine_valve.write_text(valve.replace("t_ms = [6.0, 8.0, 9.0]", "t_ms = [16.0, 18.0, 19.0]"))
    machine = tmp_path / "mine.toml"
    machine.write_text((geometries_dir() / "uniflow.toml").read_text().replace(
        'valve_files = ["solenoid", "injector"]', 'valve_files = ["my_solenoid.toml", "injector"]'))
    spec = load_machine(str(machine))
    assert spec.valves["solenoid"]["delay"]["t_ms"] == [16.0, 18.0, 19.0]
    spec.valves["solenoid"]["delay"]["t_ms"][0] = 99.0  # a caller's change stays its own
    again = load_machine(str(machine))
    assert again is not spec and again.valves["solenoid"]["delay"]["t_ms"] == [16.0, 18.0, 19.0]
    mine_valve.write_text(valve.replace("t_ms = [6.0, 8.0, 9.0]", "t_ms = [26.0, 28.0, 29.0]"))  # same size
    assert load_machine(str(machine)).valves["solenoid"]["delay"]["t_ms"] == [26.0, 28.0, 29.0]


def test_each_caller_owns_its_transport_fit():
    first = transport_fit("nitrogen")
    first["mu"][0] = -1.0
    assert transport_fit("nitrogen")["mu"][0] > 0.0


def _uniflow_copy(tmp_path, name: str, edit=lambda s: s):
    p = tmp_path / f"{name}.toml"
    p.write_text(edit((geometries_dir() / "uniflow.toml").read_text().replace('name = "uniflow"', f'name = "{name}"')))
    return p


def test_a_machine_file_is_checked_once_per_content_and_again_when_it_changes(tmp_path, monkeypatch):
    import expander_sim.machine.spec as spec_mod

    calls = []
    real = spec_mod.check_machine_file
    monkeypatch.setattr(spec_mod, "check_machine_file", lambda label, data: (calls.append(label), real(label, data)))
    p = _uniflow_copy(tmp_path, "memo_probe_a")
    load_machine(str(p))
    load_machine(str(p))
    assert len(calls) == 1  # the same data: its checks passed already
    p.write_text(p.read_text().replace("bore_mm = { value = 18.0", "bore_mm = { value = 18.1"))
    assert load_machine(str(p)).data["geometry"]["bore_mm"]["value"] == 18.1
    assert len(calls) == 2  # edited: checked again


def test_a_file_that_passed_its_checks_and_is_then_broken_fails_at_its_next_load(tmp_path):
    import pytest

    from expander_sim.errors import InputError

    p = _uniflow_copy(tmp_path, "memo_probe_b")
    load_machine(str(p))
    p.write_text(p.read_text().replace("bore_mm = { value = 18.0", "bore_mm = { value = -18.0"))
    with pytest.raises(InputError, match="bore_mm"):
        load_machine(str(p))
    with pytest.raises(InputError, match="bore_mm"):  # a failed check is not remembered as passed
        load_machine(str(p))
    # a valve file beside the machine, accepted once, then broken in a way only its own check sees
    valve = (valves_dir() / "solenoid.toml").read_text()
    mine_valve = tmp_path / "my_solenoid.toml"
    mine_valve.write_text(valve)
    q = _uniflow_copy(tmp_path, "memo_probe_c", lambda s: s.replace(
        'valve_files = ["solenoid", "injector"]', 'valve_files = ["my_solenoid.toml", "injector"]'))
    load_machine(str(q))
    mine_valve.write_text(valve.replace("t_ms = [6.0, 8.0, 9.0]", "t_ms = [6.0, -8.0, 9.0]"))
    with pytest.raises(InputError, match="delay"):
        load_machine(str(q))


def test_a_machine_whose_timing_table_went_missing_fails_as_at_its_first_load(tmp_path, monkeypatch):
    # the schema check reads whether the named timing tables exist (in the data root of now): a table renamed
    # away, or a data root without it, fails the next load as it would have failed the first
    import shutil

    import pytest

    from expander_sim.errors import InputError
    from expander_sim.paths import data_root

    root = tmp_path / "data"
    for d in ("geometries", "valves"):
        shutil.copytree(data_root() / d, root / d)
    monkeypatch.setenv("EXPSIM_DATA", str(root))
    load_machine("uniflow")
    csv = root / "valves" / "timings" / "uniflow_solenoid.csv"
    csv.rename(csv.with_suffix(".bak"))
    with pytest.raises(InputError, match="timing_tables.solenoid"):
        load_machine("uniflow")
    csv.with_suffix(".bak").rename(csv)
    load_machine("uniflow")
    other = tmp_path / "other"
    shutil.copytree(root, other)
    (other / "valves" / "timings" / "uniflow_solenoid.csv").unlink()
    monkeypatch.setenv("EXPSIM_DATA", str(other))
    with pytest.raises(InputError, match="timing_tables.solenoid"):
        load_machine("uniflow")


def test_a_byte_order_mark_is_not_data_and_an_unreadable_file_is_one_error(tmp_path):
    import os

    import pytest

    from expander_sim.errors import InputError

    plain = (geometries_dir() / "pdsim_piston.toml").read_bytes()
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + plain)
    assert read_toml(p, "geometry") == read_toml(geometries_dir() / "pdsim_piston.toml", "geometry")
    if os.path.exists("/proc/self/mem"):  # a file that opens but cannot be read (EIO)
        with pytest.raises(InputError, match="a readable TOML file"):
            read_toml("/proc/self/mem", "geometry")


def test_a_user_machine_sample_is_shared_read_only_and_made_again_when_its_file_changes(tmp_path):
    """The user builder's memo (machine/builders/user.py): the same arrays for the same file at another operating
    point (its area laws are in shaft angle), read-only; an edit of the file, even of the same size, samples again;
    each caller owns the sample's containers."""
    import numpy as np
    import pytest

    from expander_sim.machine import OperatingPoint

    text = (geometries_dir() / "pdsim_piston.toml").read_text()
    p = tmp_path / "mine.toml"
    p.write_text(text)

    def sample(rpm):
        return load_machine(str(p)).sample(OperatingPoint(rpm=rpm, p_supply=5e5, p_exhaust=1e5, fluid_name="nitrogen"))

    a, b = sample(3000.0), sample(1200.0)
    assert b.V is a.V and all(pb.CA is pa.CA for pa, pb in zip(a.paths, b.paths))
    with pytest.raises(ValueError):
        a.V[0, 0] = 1.0
    b.paths.append(b.paths[0])
    b.timing["x"] = 1
    c = sample(3000.0)
    assert len(c.paths) == len(a.paths) and "x" not in c.timing
    close = [ln for ln in text.splitlines() if "close_deg" in ln][0]
    edited = close.replace("close_deg = 4", "close_deg = 5") if "close_deg = 4" in close else None
    assert edited is not None and len(edited) == len(close)
    p.write_text(text.replace(close, edited))
    d = sample(3000.0)
    assert d.V is not a.V and not all(np.array_equal(pd.CA, pa.CA) for pa, pd in zip(a.paths, d.paths))


def test_point_states_are_memoised_by_fluid_and_numbers_and_errors_are_not(monkeypatch):
    """assemble.point_states: a repeated point is the same record, equal to a fresh computation; a bad point
    raises every time; a fluid whose table is another object (built again) is looked up afresh."""
    import pytest

    from expander_sim import assemble as asm
    from expander_sim.errors import InputError
    from expander_sim.fluids import get_fluid

    asm._POINTS.clear()
    a = asm.point_states("nitrogen", 5e5, 300.0, 1e5)
    assert asm.point_states("nitrogen", 5e5, 300.0, 1e5) is a
    asm._POINTS.clear()
    fresh = asm.point_states("nitrogen", 5e5, 300.0, 1e5)
    assert fresh is not a and fresh == a
    assert asm.point_states("nitrogen", 6e5, 300.0, 1e5).supply.p == 6e5
    for _ in range(2):
        with pytest.raises(InputError, match="p"):
            asm.point_states("nitrogen", 0.5e5, 300.0, 1e5)  # below the exhaust pressure
    other = get_fluid("nitrogen")
    clone = type(other).__new__(type(other))
    clone.__dict__.update(other.__dict__)
    monkeypatch.setattr(asm, "get_fluid", lambda name: clone)
    assert asm.point_states("nitrogen", 5e5, 300.0, 1e5).fluid is clone


def test_a_loaded_machine_is_a_copy_of_its_own_and_a_new_valve_file_in_its_folder_is_found(tmp_path):
    """load_machine keeps a pickled copy of each spec it built (machine/spec.py _LOADED): a caller's change to its
    spec never reaches the next load, and a valve file that appears where the name now resolves first is read."""
    machine = tmp_path / "mine.toml"
    machine.write_text((geometries_dir() / "uniflow.toml").read_text().replace(
        'valve_files = ["solenoid", "injector"]', 'valve_files = ["my_valve", "injector"]'))
    valve = (valves_dir() / "solenoid.toml").read_text()
    (tmp_path / "my_valve.toml").write_text(valve.replace('name = "solenoid"', 'name = "solenoid"', 1))
    spec = load_machine(str(machine))
    spec.data["geometry"]["bore_mm"]["value"] = 1.0
    spec.calibration.clear()
    again = load_machine(str(machine))
    assert again.data["geometry"]["bore_mm"]["value"] == 18.0 and again.calibration
    # the same name, now a file of another content beside the machine: read, not the copy kept
    (tmp_path / "my_valve.toml").write_text(valve.replace("t_ms = [6.0, 8.0, 9.0]", "t_ms = [7.0, 8.0, 9.0]"))
    assert load_machine(str(machine)).valves["solenoid"]["delay"]["t_ms"] == [7.0, 8.0, 9.0]
