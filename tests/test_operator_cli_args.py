"""The operator's command line: every global option before or after the verb, same meaning, for
every verb (the robot's, ``topic`` and ``bag``)."""

from __future__ import annotations

import math

import pytest

from hopper_tools.cli import GLOBAL_OPTIONS, _subparsers, build_parser, parse_args

COMMANDS = [
    ["status"],
    ["hop", "--range", "0.5"],
    ["goto", "1", "2"],
    ["charge", "0.3"],
    ["steer", "10"],
    ["release"],
    ["param", "get", "cycle", "mu_s"],
    ["topic", "echo", "odom", "--count", "1"],
    ["topic", "list"],
    ["bag", "info", "f.mcap"],
    ["bag", "recover", "a.mcap", "b.mcap"],
    ["energy"],
    ["keys", "list"],
    ["keys", "new", "--id", "a", "--who", "A"],
    ["commission", "scan"],
    ["commission", "set-id", "1", "2"],
]


@pytest.mark.parametrize("command", COMMANDS, ids=lambda c: c[0])
def test_global_options_mean_the_same_before_and_after_the_subcommand(command: list[str]) -> None:
    given = ["--json", "--timeout", "3", "--op-timeout", "7"]
    before, rest_b = parse_args([*given, *command])
    after, rest_a = parse_args([*command, *given])
    mixed, rest_m = parse_args(["--json", *command, "--timeout=3", "--op-timeout", "7"])
    assert rest_b == rest_a == rest_m == []
    for ns in (before, after, mixed):
        assert (ns.json, ns.timeout, ns.op_timeout) == (True, 3.0, 7.0)
    plain, _ = parse_args(command)
    assert (plain.json, plain.timeout, plain.op_timeout) == (False, 15.0, 600.0)


def test_every_help_lists_every_global_option() -> None:
    parser = build_parser()
    flags = [f for names, _ in GLOBAL_OPTIONS for f in names]
    helps = [parser.format_help()] + [p.format_help() for p in _subparsers(parser)]
    assert len(helps) > 15  # the verbs, and the actions of topic and bag
    for text in helps:
        for flag in flags:
            assert flag in text, (flag, text[:80])


def test_a_hop_needs_no_heading() -> None:
    ns, _ = parse_args(["hop", "--range", "0.5", "--json"])
    assert ns.heading is None and ns.range == 0.5 and ns.json


def test_the_energy_override_is_a_flag_of_hop_and_charge_only() -> None:
    ns, _ = parse_args(["hop", "--charge", "0.4", "--override-energy"])
    assert ns.override_energy and ns.charge == 0.4
    assert not parse_args(["hop"])[0].override_energy
    ns, _ = parse_args(["charge", "0.5", "--override-energy", "--json"])
    assert ns.override_energy and ns.level == 0.5 and ns.json
    _, rest = parse_args(["discharge", "--override-energy"])
    assert rest == ["--override-energy"]  # left over: the command refuses it (usage, 64)


def test_topic_and_bag_are_verbs_of_the_one_command() -> None:
    ns, rest = parse_args(["--json", "topic", "echo", "odom", "--timeout", "4"])
    assert rest == [] and (ns.command, ns.action, ns.topic) == ("topic", "echo", "odom")
    assert ns.json and ns.timeout == 4.0
    ns, rest = parse_args(["bag", "--json", "plot", "f.mcap", "--out", "d"])
    assert rest == [] and (ns.command, ns.action, str(ns.file), str(ns.out)) == (
        "bag",
        "plot",
        "f.mcap",
        "d",
    )
    assert ns.json


def test_status_says_the_energy_verdict_its_reason_and_when() -> None:
    from hopper_tools.cli import energy_text

    base = {"hop_allowed": False, "energy_reason": "wait: pack 41 % < night floor 62 %"}
    assert energy_text({**base, "next_hop_in_s": 1800.0}) == (
        "energy: no hop now: wait: pack 41 % < night floor 62 %; next hop in 30 min"
    )
    assert energy_text({**base, "next_hop_in_s": math.inf}).endswith("no hop foreseen")
    assert energy_text({"hop_allowed": True, "energy_reason": "", "next_hop_in_s": 0.0}) == (
        "energy: a hop is affordable now"
    )
    none = {"hop_allowed": None, "energy_reason": "", "next_hop_in_s": math.nan}
    assert energy_text(none) == "energy: unknown (no power/budget heard)"


@pytest.mark.parametrize(
    "command",
    [
        ["hop"],
        ["charge", "0.3"],
        ["abort"],
        ["goto", "1", "2"],
        ["param", "set", "cycle", "a", "1"],
    ],
    ids=lambda c: c[0],
)
def test_a_signed_command_without_a_key_is_a_usage_error_before_anything_is_sent(
    command: list[str], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import rclpy

    from hopper_tools.cli import main

    monkeypatch.delenv("HOPPER_KEY", raising=False)
    monkeypatch.delenv("HOPPER_AUTH_DIR", raising=False)
    assert main(command) == 64
    err = capsys.readouterr().err
    assert "--key FILE" in err and "$HOPPER_KEY" in err and "$HOPPER_AUTH_DIR" in err
    assert not rclpy.ok()  # no ROS context was made: nothing was sent


def test_a_key_file_that_does_not_load_is_a_usage_error(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import rclpy

    from hopper_tools.cli import main

    monkeypatch.setenv("HOPPER_KEY", "/nonexistent/hopper-key.yaml")
    assert main(["--timeout", "1", "reset"]) == 64
    assert "HOPPER_KEY" in capsys.readouterr().err
    assert not rclpy.ok()
