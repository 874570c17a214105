"""palpate.identify's errors name the Python parameter (``model=``, ``env_position=`` ...) and
list it in ``err.parameters``; ``palpate identify`` says the flag (``--model``) instead."""
import pickle

import numpy as np
import pytest

import palpate
from palpate.cli.commands.common import flag_wording, to_flags
from palpate.cli.commands.identify import FLAGS
from palpate.cli.entry import main
from palpate.errors import PalpateInputError, RecordingError

GOOD = "t,x,f\n" + "\n".join(f"{i * 1e-3:.6g},{1e-5 * i:.6g},"
                             f"{max(0.0, 25 * (1e-5 * i - 1e-3)):.6g}" for i in range(400)) + "\n"


def _arrays():
    t = np.arange(400) * 1e-3
    x = 1e-5 * np.arange(400)
    return t, x, np.maximum(0.0, 25 * (x - 1e-3))


# (keyword arguments, parameters named, the API's words, the CLI's flags, its words)
CASES = {
    "model": (dict(model="maxwell"), ("model",), "unknown model='maxwell'; allowed: kv, hc",
              ["--model", "maxwell"], "unknown --model 'maxwell'; allowed: kv, hc"),
    "method": (dict(method="rls"), ("method",), "unknown method='rls'; allowed:",
               ["--method", "rls"], "unknown --method 'rls'; allowed:"),
    "method-model": (dict(method="double-stage"), ("method", "model"),
                     "method='double-stage' does not fit model=kv",
                     ["--method", "double-stage"],
                     "--method 'double-stage' does not fit --model kv"),
    "option": (dict(options={"stage1": "fixed"}), ("method",),
               "option 'stage1' is not an option of method='kelvin-voigt'", None,
               "option 'stage1' is not an option of --method 'kelvin-voigt'"),
    "conflict": (dict(env_position=0.001, contact="threshold"), ("env_position", "contact"),
                 "env_position= and contact= exclude each other", None,
                 "--env-position and --contact exclude each other"),
    "contact": (dict(contact="goertzel"), ("contact",), "contact='goertzel': allowed: threshold",
                None, "--contact 'goertzel': allowed: threshold"),
    "velocity-method": (dict(velocity_method="spline"), ("velocity_method",),
                        "velocity_method='spline': allowed:", None,
                        "--velocity-method 'spline': allowed:"),
    "force-sign": (dict(force_sign="up"), ("force_sign",), "force_sign='up': allowed:", None,
                   "--force-sign 'up': allowed:"),
    "range": (dict(range="0.01:0.001"), ("range",), "range=0.01:0.001: needs 0 <= DMIN < DMAX",
              ["--range", "0.01:0.001"], "--range 0.01:0.001: needs 0 <= DMIN < DMAX"),
    "range-text": (dict(range="deep"), ("range",), "range='deep': expected DMIN:DMAX",
                   ["--range", "deep"], "--range 'deep': expected DMIN:DMAX"),
    "tare": (dict(tare="zero"), ("tare",), "tare='zero': allowed: auto, none or a force in N",
             ["--tare", "zero"], "--tare 'zero': allowed: auto, none or a force in N"),
    "force-threshold": (dict(force_threshold=-1.0), ("force_threshold",),
                        "force_threshold=-1.0: must be positive (N)",
                        ["--force-threshold", "-1"],
                        "--force-threshold -1.0: must be positive (N)"),
    "savgol-window": (dict(velocity_method="savitzky-golay", savgol_window=4),
                      ("savgol_window",), "savgol_window=4: must be odd",
                      ["--velocity-method", "savitzky-golay", "--savgol-window", "4"],
                      "--savgol-window 4: must be odd"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_api_names_the_python_parameter(case):
    kw, names, words, _, _ = CASES[case]
    with pytest.raises(PalpateInputError) as exc:
        palpate.identify(_arrays(), **{"model": "kv", **kw})
    assert exc.value.parameters == names
    assert words in str(exc.value), str(exc.value)
    assert "--" not in str(exc.value)


def test_a_file_without_its_columns_names_the_parameters(tmp_path):
    path = tmp_path / "good.csv"
    path.write_text(GOOD)
    with pytest.raises(PalpateInputError) as exc:
        palpate.identify(path, time="t")
    assert exc.value.parameters == ("position", "force")
    assert "give the column of position=, force=" in str(exc.value)


@pytest.mark.parametrize("case", sorted(c for c in CASES if CASES[c][3] is not None))
def test_the_cli_says_the_flag(tmp_path, capsys, case):
    good = tmp_path / "good.csv"
    good.write_text(GOOD)
    _, _, _, argv, words = CASES[case]
    args = ["identify", str(good), "--time", "t", "--position", "x", "--force", "f",
            "--model", "kv", *argv]
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and words in err, err


@pytest.mark.parametrize("case", sorted(CASES))
def test_each_message_translates_to_todays_cli_words(case):
    _, names, words, _, cli_words = CASES[case]
    assert to_flags(words, names, FLAGS) == cli_words


def test_flag_wording_keeps_the_type_and_leaves_other_errors_alone():
    with pytest.raises(RecordingError) as exc, flag_wording({"time": "--t"}):
        raise RecordingError("/data/time=3.csv: time= is missing", parameters=("time",))
    assert str(exc.value) == "/data/time=3.csv: --t is missing"
    assert exc.value.parameters == ("time",)
    with pytest.raises(PalpateInputError, match="^model=1 stays$"), flag_wording(FLAGS):
        raise PalpateInputError("model=1 stays")  # names no parameter
    with pytest.raises(KeyError), flag_wording(FLAGS):
        raise KeyError("model=")


def test_the_parameters_survive_pickling():
    err = PalpateInputError("unknown model='x'", parameters=["model"])
    back = pickle.loads(pickle.dumps(err))
    assert back.parameters == ("model",) and str(back) == str(err)
    assert PalpateInputError("plain").parameters == ()
