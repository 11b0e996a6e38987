"""dataArray.h compiles for the AVR (avr-g++ for the UNO's MCU) and for the host (g++), and holds the plan."""

import shutil
import subprocess

import pytest

from gridwalk.firmware import toolchain
from gridwalk.export.data_array import render_header
from gridwalk.grid import Grid
from gridwalk.motion import plan_motion as _plan_motion
from gridwalk.route import table1_coords

from samples import PAPER

MAIN = r"""
#include "dataArray.h"
#include <stdio.h>
int main(void) {
  unsigned long calls = 0;
  for (int i = 0; i < GW_PLAN_LEN; ++i) calls += gw_plan_count[i];
  printf("%d %d %lu %lu\n", GW_ROUTE_LEN, GW_PLAN_LEN, calls, (unsigned long)GW_PLAN_CALLS);
  for (int i = 0; i < GW_ROUTE_LEN; ++i) printf("%d", gw_route_actions[i]);
  printf("\n%d,%d %d,%d\n", gw_route_coords[0][0], gw_route_coords[0][1],
         gw_route_cells[GW_ROUTE_LEN][0], gw_route_cells[GW_ROUTE_LEN][1]);
  for (int i = 0; i < GW_PLAN_LEN; ++i) printf("%d:%u ", gw_plan_prim[i], gw_plan_count[i]);
  printf("\n");
  return 0;
}
"""

AVR_MAIN = r"""
#include "dataArray.h"
volatile uint16_t sink;
int main(void) {
  for (uint8_t i = 0; i < GW_PLAN_LEN; ++i) sink += pgm_read_word(&gw_plan_count[i]) + pgm_read_byte(&gw_plan_prim[i]);
  for (uint8_t i = 0; i < GW_ROUTE_LEN; ++i) sink += pgm_read_byte(&gw_route_actions[i]);
  sink += pgm_read_word(&gw_route_coords[GW_ROUTE_LEN][1]);
  return 0;
}
"""


def plan_motion(actions):
    return _plan_motion(actions, forward_multiplier=9, turn_calls=(10, 9))


def paper_header():
    g = Grid(PAPER)
    actions = [1, 1, 2, 1, 2, 2]
    cells = [(0, 0), (1, 0), (2, 0), (2, 1), (3, 1), (3, 2), (3, 3)]
    return render_header(actions, cells, table1_coords(g, cells), plan_motion(actions))


def test_host_gpp_compiles_and_reads_the_plan(tmp_path):
    gpp = shutil.which("g++")
    if gpp is None:
        pytest.skip("no g++ on this machine")
    (tmp_path / "dataArray.h").write_text(paper_header())
    (tmp_path / "main.cpp").write_text(MAIN)
    subprocess.run([gpp, "-std=c++11", "-Wall", "-Wextra", "-Werror", "-o", str(tmp_path / "m"),
                    str(tmp_path / "main.cpp")], check=True)
    out = subprocess.run([str(tmp_path / "m")], check=True, capture_output=True, text=True).stdout.split("\n")
    assert out[0] == "6 9 83 83"
    assert out[1] == "112122"
    assert out[2] == "0,3 3,3"
    assert out[3].split() == ["0:9", "0:9", "2:10", "0:9", "3:9", "0:9", "2:10", "0:9", "0:9"]


def test_avr_gpp_compiles_it_into_flash(tmp_path):
    avr = shutil.which("avr-g++")
    if avr is None:
        pytest.fail("avr-g++ missing: `make test` installs it (make apt)")
    (tmp_path / "dataArray.h").write_text(paper_header())
    (tmp_path / "main.cpp").write_text(AVR_MAIN)
    elf = tmp_path / "m.elf"
    subprocess.run([avr, f"-mmcu={toolchain('MCU')}", "-Os", "-std=gnu++11", "-Wall", "-Werror", "-o", str(elf),
                    str(tmp_path / "main.cpp")], check=True)
    # The plan sits in flash (.text/.progmem), not in SRAM (.data).
    size = subprocess.run(["avr-size", "-A", str(elf)], check=True, capture_output=True, text=True).stdout
    data = [line for line in size.splitlines() if line.startswith(".data")]
    assert not data or int(data[0].split()[1]) < 16


def test_header_refuses_empty_or_inconsistent_input():
    with pytest.raises(ValueError):
        render_header([], [(0, 0)], [(0, 0)], [])
    with pytest.raises(ValueError):
        render_header([1], [(0, 0)], [(0, 0)], plan_motion([1]))


@pytest.mark.parametrize("first", ["dataArray.h", "gw_profile.h"])
def test_both_headers_share_one_preamble(tmp_path, first):
    """dataArray.h and gw_profile.h carry the same preamble, read once, so they include in either order."""
    from gridwalk.export.robot_tables import export
    from gridwalk.robot import load_profile

    gpp = shutil.which("g++")
    if gpp is None:
        pytest.skip("no g++ on this machine")
    export(load_profile(), tmp_path, golden=False)
    (tmp_path / "dataArray.h").write_text(paper_header())
    def pre(text):
        return text[text.index("/* The preamble"):text.index("#endif /* GW_PREAMBLE */")]

    assert pre((tmp_path / "dataArray.h").read_text()) == pre((tmp_path / "gw_profile.h").read_text())
    second = "gw_profile.h" if first == "dataArray.h" else "dataArray.h"
    (tmp_path / "both.cpp").write_text(f'#include "{first}"\n#include "{second}"\n'
                                       "int main(void) { return gw_plan_prim[0] + GW_GAIT_STAND - GW_PRIM_COUNT; }\n")
    subprocess.run([gpp, "-std=c++11", "-Wall", "-Wextra", "-Werror", "-I", str(tmp_path), "-o",
                    str(tmp_path / "both"), str(tmp_path / "both.cpp")], check=True)


def test_comment_text_cannot_close_the_top_comment():
    """Every line of a header's top comment goes through the one escape rule (c_file), the calibration title too."""
    from gridwalk.export.data_array import render_plan_header
    from gridwalk.motion import MotionStep

    text = render_plan_header([MotionStep("forward", 2, 0, "x */ #define EVIL 1")], title="a */ b\n#include <x>")
    top = text[:text.index("#ifndef")]
    assert top.count("*/") == 1 and top.rstrip().endswith("*/") and "\n#" not in top
