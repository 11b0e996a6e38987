"""avr-gcc builds: the paper plan and a 256-step plan within 75 % of the UNO's flash and half its SRAM (the
budget with the serial link in; static SRAM, the stack needs the rest); any valid
plan's header compiles; a header whose arrays disagree with its lengths does not."""
import random

import pytest

from fwhelpers import header_for, make, random_plan

from gridwalk import firmware as fwmod

# with the serial link in: 75 % of the flash, half the SRAM (static; the stack needs the rest)
BUDGET_FLASH, BUDGET_SRAM = fwmod.memory()[0] * 3 // 4, fwmod.memory()[1] // 2


def _build(tmp_path, plan_dir, profile_dir, *extra):
    r = make(f"BUILD={tmp_path / 'b'}", f"PLAN_DIR={plan_dir}", f"PROFILE_DIR={profile_dir}", *extra, "all")
    return r, tmp_path / "b" / "gridwalk.elf"


def test_paper_plan_within_budget(tmp_path, profile_dir, paper_dir):
    r, elf = _build(tmp_path, paper_dir, profile_dir)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (tmp_path / "b" / "gridwalk.hex").is_file()
    s = fwmod.elf_sizes(elf)
    print(f"paper plan: {s.text()}")
    assert s.flash <= BUDGET_FLASH and s.sram <= BUDGET_SRAM
    out = make(f"BUILD={tmp_path / 'b'}", f"PLAN_DIR={paper_dir}", f"PROFILE_DIR={profile_dir}", "size")
    assert "Program:" in out.stdout and "Data:" in out.stdout


def test_256_step_plan_within_budget(tmp_path, profile_dir):
    plan = random_plan(random.Random(256), 256, max_count=65535)
    (tmp_path / "plan").mkdir()
    (tmp_path / "plan" / "dataArray.h").write_text(header_for(plan))
    r, elf = _build(tmp_path, tmp_path / "plan", profile_dir)
    assert r.returncode == 0, r.stdout + r.stderr
    s = fwmod.elf_sizes(elf)
    print(f"256-step plan: {s.text()}")
    assert s.flash <= BUDGET_FLASH and s.sram <= BUDGET_SRAM


@pytest.mark.parametrize("seed,n", [(1, 1), (2, 2), (3, 37), (4, 255)])
def test_any_valid_plan_compiles(tmp_path, profile_dir, seed, n):
    plan = random_plan(random.Random(seed), n, max_count=[1, 9, 65535][seed % 3])
    (tmp_path / "plan").mkdir()
    (tmp_path / "plan" / "dataArray.h").write_text(header_for(plan))
    r, _ = _build(tmp_path, tmp_path / "plan", profile_dir)
    assert r.returncode == 0, r.stdout + r.stderr


def test_padded_header_is_refused_before_moving(tmp_path, profile_dir):
    """GW_PLAN_LEN larger than the initialisers: C pads with zeros, so it compiles; the firmware's plan check
    then refuses the zero-count step before the first pose (the host build runs the same runner)."""
    text = header_for([{"primitive": "forward", "count": 2}, {"primitive": "turn_left", "count": 1}])
    text = text.replace("#define GW_PLAN_LEN 2", "#define GW_PLAN_LEN 3")
    (tmp_path / "plan").mkdir()
    (tmp_path / "plan" / "dataArray.h").write_text(text)
    r = make(f"BUILD={tmp_path / 'b'}", f"PLAN_DIR={tmp_path / 'plan'}", f"PROFILE_DIR={profile_dir}", "host")
    assert r.returncode == 0, r.stdout + r.stderr
    import subprocess
    out = subprocess.run([str(tmp_path / "b" / "host" / "gw_host"), "plan"], capture_output=True, text=True)
    assert out.returncode == 1 and out.stdout == "# error\n"
