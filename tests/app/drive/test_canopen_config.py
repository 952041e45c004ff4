"""Bad CANopen settings and EDS files are refused at start, in words, before the bus."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest

from app.drive.build import build_drive
from app.drive.canopen import cia402
from app.drive.canopen.bus_load import bus_load, check_cycle_period, cycle_bits, frame_bits
from app.drive.canopen.errors import CanopenConfigError
from app.drive.canopen.master import CanopenDrive
from app.drive.canopen.object_dictionary import EDS_PATH, REQUIRED, load_dictionary
from app.drive.canopen.sdo_abort_codes import abort_words
from app.drive.simulator import SimulatedDrive
from app.drive.state_machine import Command, DriveState
from app.settings import Settings
from cdpr_core import RobotConfig


def _eds_without(tmp_path: Path, index: int) -> Path:
    """The repository's EDS with the object ``index`` (and its sub-indices) cut out."""
    text = EDS_PATH.read_text()
    blocks = text.split("\n\n")
    tag = f"[{index:04X}"
    kept = [b for b in blocks if not b.startswith(tag)]
    assert len(kept) < len(blocks)
    path = tmp_path / "broken.eds"
    path.write_text("\n\n".join(kept))
    return path


def test_the_repository_eds_has_every_object_the_link_needs() -> None:
    od = load_dictionary()
    assert all(index in od for index in REQUIRED)
    assert od[0x1000].default == 0x00020192  # CiA 402 device profile


@pytest.mark.parametrize("index", [0x6041, 0x60C1, 0x1A02, 0x1017])
def test_an_eds_lacking_a_required_object_is_refused_naming_it(
    tmp_path: Path, robot: RobotConfig, index: int
) -> None:
    path = _eds_without(tmp_path, index)
    with pytest.raises(CanopenConfigError, match=f"0x{index:04X} {REQUIRED[index]}"):
        load_dictionary(path)
    with pytest.raises(CanopenConfigError, match="lacks 1 object"):
        CanopenDrive(robot, eds_path=path)


def test_a_missing_eds_file_is_refused(tmp_path: Path) -> None:
    with pytest.raises(CanopenConfigError, match="does not exist"):
        load_dictionary(tmp_path / "nope.eds")


@pytest.mark.parametrize("ids", [(0, 3), (2, 128), (2, 2), (2,)])
def test_node_ids_outside_1_127_or_shared_are_refused(
    robot: RobotConfig, ids: tuple[int, ...]
) -> None:
    with pytest.raises(CanopenConfigError, match=r"outside 1\.\.127|share|two node ids"):
        CanopenDrive(robot, ids)


def test_a_cycle_period_the_bus_cannot_carry_for_two_axes_is_refused(robot: RobotConfig) -> None:
    with pytest.raises(CanopenConfigError, match=r"needs 125% of a 1 Mbit/s bus for 2 axes"):
        CanopenDrive(robot, cycle_period_ms=1.0)
    with pytest.raises(CanopenConfigError, match="positive"):
        check_cycle_period(0.0)
    assert check_cycle_period(4.0) == pytest.approx(0.3126, abs=1e-4)


def test_an_unknown_interface_is_refused(robot: RobotConfig) -> None:
    with pytest.raises(CanopenConfigError, match="unknown CAN interface 'nosuchcan'"):
        CanopenDrive(robot, interface="nosuchcan")


def test_a_period_of_no_whole_control_cycles_is_refused(robot: RobotConfig) -> None:
    with pytest.raises(CanopenConfigError, match="whole cycles"):
        CanopenDrive(robot, cycle_period_ms=4.5)


def test_bus_load_is_counted_from_worst_case_frame_sizes() -> None:
    assert frame_bits(0) == 55 and frame_bits(8) == 135  # SYNC; a full frame
    # SYNC + per axis: RPDO2 (4 bytes) and TPDOs of 6, 8, 8 and 6 bytes
    assert cycle_bits(2) == 55 + 2 * (95 + 115 + 135 + 135 + 115)
    assert bus_load(4.0) == pytest.approx((1245 / 4e-3 + 2 * 65 / 0.1) / 1e6)


@pytest.mark.parametrize(
    ("field", "value", "words"),
    [
        ("can_node_ids", (2, 200), "outside 1..127"),
        ("can_cycle_period_ms", 1.0, "needs 125%"),
        ("can_interface", "nosuchcan", "unknown CAN interface"),
    ],
)
def test_build_drive_refuses_bad_settings_before_starting_anything(
    robot: RobotConfig, field: str, value: object, words: str
) -> None:
    settings = Settings(drive="canopen", can_channel="never-opened", **{field: value})  # type: ignore[arg-type]
    threads = threading.active_count()
    with pytest.raises(CanopenConfigError, match=words.replace(".", r"\.")):
        build_drive(settings, robot)
    assert threading.active_count() == threads  # no bus, no twin, no notifier was started


def test_the_simulated_drive_stays_the_default(robot: RobotConfig) -> None:
    assert isinstance(build_drive(Settings(), robot), SimulatedDrive)


def test_statuswords_and_controlwords_follow_cia_402() -> None:
    for state in DriveState:
        assert cia402.state_of(cia402.statusword(state) | cia402.SW_TARGET_REACHED) is state
    on = DriveState.OPERATION_ENABLED
    assert cia402.command_of(0x07, on) is Command.DISABLE_OPERATION
    assert cia402.command_of(0x07, DriveState.READY_TO_SWITCH_ON) is Command.SWITCH_ON
    assert cia402.command_of(0x0F | cia402.CW_IP_ENABLE, on) is Command.ENABLE_OPERATION
    assert cia402.command_of(0x02, on) is Command.QUICK_STOP


def test_sdo_abort_codes_are_given_in_words() -> None:
    assert abort_words(0x06090032) == "SDO abort 0x06090032 (value of parameter written too low)"
    assert "does not know" in abort_words(0x12345678)
