"""The README's generated tables: blocks between markers, rewritten from the boards, sections for new boards."""

from __future__ import annotations

import shutil
from pathlib import Path

from ind_sb3.leaderboard import main
from ind_sb3.results.board_io import append_row, read_leaderboard
from ind_sb3.results.markdown import to_markdown
from ind_sb3.results.ranking import improvement, summarize
from ind_sb3.results.readme import find_blocks, update

from .helpers import PROJECT_ROOT, make_row


def _project(tmp_path: Path, readme: str) -> Path:
    (tmp_path / "leaderboards").mkdir()
    (tmp_path / "README.md").write_text(readme)
    return tmp_path / "README.md"


def _fill(board: Path) -> None:
    for seed, (dqn, idle) in enumerate([(20.0, 10.0), (22.0, 11.0), (25.0, 9.0)]):
        append_row(board, make_row(experiment=board.stem, algo="dqn", seed=seed, score=dqn))
        append_row(board, make_row(experiment=board.stem, algo="idle", seed=seed, score=idle, train_budget="none"))


def test_a_stale_block_is_rewritten_and_check_fails_until_then(tmp_path: Path, capsys) -> None:
    readme = _project(
        tmp_path, "# x\n\n<!-- board:toy:ranking:score -->\n| 1 | dqn | 3 | 99.9 |\n<!-- /board -->\n\nend\n"
    )
    _fill(tmp_path / "leaderboards" / "toy.csv")
    before = readme.read_text()
    assert main(["--readme", str(readme), "--check"]) == 1
    assert readme.read_text() == before  # --check changes nothing
    assert main(["--readme", str(readme)]) == 0
    expected = to_markdown(summarize(read_leaderboard(tmp_path / "leaderboards" / "toy.csv")))
    text = readme.read_text()
    assert f"<!-- board:toy:ranking:score -->\n{expected}\n<!-- /board -->" in text
    assert "99.9" not in text and text.startswith("# x\n") and text.endswith("\n\nend\n")
    assert main(["--readme", str(readme), "--check"]) == 0
    # A new row changes the board: the README is stale again.
    append_row(tmp_path / "leaderboards" / "toy.csv", make_row(experiment="toy", algo="dqn", seed=3, score=1.0))
    assert update(readme, tmp_path / "leaderboards")[1] == ["board:toy:ranking:score"]
    capsys.readouterr()


def test_a_board_without_blocks_gets_a_section_from_the_template(tmp_path: Path) -> None:
    readme = _project(tmp_path, "# x\n\n## Leaderboards\n\nintro\n\n## Performance\n\nfast\n")
    _fill(tmp_path / "leaderboards" / "intersection.csv")
    shutil.copy(PROJECT_ROOT / "leaderboards" / "paper.csv", tmp_path / "leaderboards" / "quick__ep3.csv")
    assert main(["--readme", str(readme)]) == 0
    text = readme.read_text()
    blocks = find_blocks(text)
    assert {b.board for b in blocks} == {"intersection"}  # boards of other settings (name__...) get none
    assert {b.kind for b in blocks} >= {"ranking", "improvement", "metrics", "runs", "figures"}
    assert text.index("### intersection") < text.index("## Performance") and text.endswith("fast\n")
    assert all(text[b.start : b.end].strip() for b in blocks if b.kind != "figures")  # filled in
    assert update(readme, tmp_path / "leaderboards")[1] == []  # and up to date


def test_the_headline_shows_a_rules_row_beside_the_baseline_behind_the_same_rules(tmp_path: Path) -> None:
    """A learner behind rules is not the board's best learner: it gets a row of its own, beside the best baseline
    that drove behind the same rules, while the row without rules keeps the best learner without them."""
    readme = _project(tmp_path, "# x\n\n<!-- board:*:headline -->\n<!-- /board -->\n")
    board = tmp_path / "leaderboards" / "zeta.csv"
    methods = {
        ("dqn", ""): [20.0, 22.0, 25.0],
        ("dqn-r", "lane_change"): [38.0, 39.0, 40.0],
        ("idle", ""): [10.0, 11.0, 9.0],
        ("idle", "lane_change"): [30.0, 31.0, 32.0],
        ("idm", ""): [34.0, 35.0, 36.0],
    }
    for (algo, rules), values in methods.items():
        budget = {"train_budget": "none"} if algo in ("idle", "idm") else {}
        for seed, score in enumerate(values):
            row = make_row(experiment="zeta", algo=algo, seed=seed, score=score, rules=rules, **budget)
            append_row(board, {**row, "config_hash": f"{algo}{rules}"})
    assert main(["--readme", str(readme)]) == 0
    body = readme.read_text().split("\n")
    start = body.index("<!-- board:*:headline -->")
    rows = [[cell.strip() for cell in line.strip("|").split("|")] for line in body[start + 3 : start + 5]]
    assert [(r[1], r[2], r[8], r[11]) for r in rows] == [
        ("none", "dqn", "idm", "35.0 [34.0, 36.0]"),
        ("lane_change", "dqn-r", "idle", "31.0 [30.0, 32.0]"),
    ]


def test_blocks_naming_a_missing_board_or_kind_are_one_line_errors(tmp_path: Path, capsys) -> None:
    readme = _project(tmp_path, "<!-- board:nope:ranking -->\n<!-- /board -->\n")
    assert main(["--readme", str(readme)]) == 2
    assert "no board" in capsys.readouterr().err
    _fill(tmp_path / "leaderboards" / "toy.csv")
    readme.write_text("<!-- board:toy:tables -->\n<!-- /board -->\n")
    assert main(["--readme", str(readme)]) == 2
    err = capsys.readouterr().err
    assert "unknown kind 'tables'" in err and err.count("\n") == 1


def test_the_budget_block_puts_each_budget_of_a_board_and_its_siblings_in_a_column(tmp_path: Path) -> None:
    readme = _project(tmp_path, "<!-- board:toy:budgets -->\n<!-- /board -->\n")
    boards = tmp_path / "leaderboards"
    for seed, (short, idle) in enumerate([(20.0, 10.0), (22.0, 11.0), (25.0, 9.0)]):
        append_row(boards / "toy.csv", make_row(experiment="toy", algo="dqn", seed=seed, score=short))
        append_row(
            boards / "toy.csv", make_row(experiment="toy", algo="idle", seed=seed, score=idle, train_budget="none")
        )
    for seed, long in enumerate([30.0, 31.0]):  # the longer budget's own board, its own config hash
        row = make_row(experiment="toy", algo="dqn", seed=seed, score=long, config_hash="beef")
        append_row(boards / "toy__ep3000.csv", {**row, "train_budget": "3000 episodes", "train_episodes": 3000})
    # Another evaluation count is another comparison: not a budget sibling.
    append_row(boards / "toy__eval5.csv", make_row(experiment="toy", algo="dqn", score=99.0, eval_episodes=5))
    assert main(["--readme", str(readme)]) == 0
    lines = readme.read_text().splitlines()
    assert lines[1] == "| method | no training | 500 episodes | 3000 episodes |"
    rows = {line.split(" | ")[0].lstrip("| "): line for line in lines[3:5]}
    assert rows.keys() == {"dqn", "idle"}
    dqn = [cell.strip() for cell in rows["dqn"].strip("|").split("|")]
    short = summarize(read_leaderboard(boards / "toy.csv")).set_index("algo").loc["dqn"]
    assert dqn[1] == "" and dqn[2] == f"{short.iqm:.1f} [{short.iqm_ci_low:.1f}, {short.iqm_ci_high:.1f}] (3)"
    assert dqn[3] == "30.5 [30.0, 31.0] (2)"
    idle = [cell.strip() for cell in rows["idle"].strip("|").split("|")]
    assert idle[1] == "10.0 [9.0, 11.0] (3)" and idle[2] == idle[3] == ""
    assert "99.0" not in readme.read_text()
    assert main(["--readme", str(readme), "--check"]) == 0


def test_the_leaderboard_command_prints_the_budget_table_when_a_board_has_siblings(tmp_path: Path, capsys) -> None:
    board = tmp_path / "toy.csv"
    _fill(board)
    assert main([str(board), "--out", str(tmp_path)]) == 0
    assert "Per training budget" not in capsys.readouterr().out  # no sibling: nothing to add
    row = make_row(experiment="toy", algo="dqn", seed=0, score=40.0, config_hash="beef")
    append_row(tmp_path / "toy__ep3000.csv", {**row, "train_budget": "3000 episodes", "train_episodes": 3000})
    assert main([str(board), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert f"Per training budget, with {tmp_path / 'toy__ep3000.csv'}:" in out
    assert "| method | no training | 500 episodes | 3000 episodes |" in out and "40.0 [40.0, 40.0] (1)" in out


def test_the_headline_block_puts_each_boards_best_learner_beside_its_best_baseline(tmp_path: Path, capsys) -> None:
    readme = _project(
        tmp_path, "# x\n\n<!-- board:*:headline -->\n<!-- /board -->\n\n<!-- board:zeta:ranking -->\n<!-- /board -->\n"
    )
    boards = tmp_path / "leaderboards"
    scores = {"dqn": [20.0, 22.0, 25.0], "ppo": [30.0, 31.0, 29.0], "idle": [10.0, 11.0, 9.0], "idm": [26.0, 27, 28]}
    for algo, values in scores.items():
        budget = {"train_budget": "none"} if algo in ("idle", "idm") else {}
        for seed, score in enumerate(values):
            crash = {"ppo": 0.1 * seed, "idm": 0.0}.get(algo, 0.5)
            row = make_row(experiment="zeta", algo=algo, seed=seed, score=score, crash_rate=crash, **budget)
            append_row(boards / "zeta.csv", row)
    _fill(boards / "alpha.csv")  # dqn above idle; no block of its own yet: it gets a section after zeta's
    assert main(["--readme", str(readme)]) == 0
    text = readme.read_text()
    body = text[text.index("<!-- board:*:headline -->") :].split("\n")
    rows = [[cell.strip() for cell in line.strip("|").split("|")] for line in body[3:5]]
    assert [row[:2] for row in rows] == [["zeta", "none"], ["alpha", "none"]]  # README order, not name order
    zeta = read_leaderboard(boards / "zeta.csv")
    ppo = summarize(zeta).set_index("algo").loc["ppo"]
    interval = f"{ppo.iqm:.1f} [{ppo.iqm_ci_low:.1f}, {ppo.iqm_ci_high:.1f}]"
    assert rows[0][2:8] == ["ppo", "3", "500 episodes", interval, "0.100", "0.800"]
    assert rows[0][8:14] == ["idm", "3", "none", "27.0 [26.0, 28.0]", "0.000", "0.800"]
    pairs = improvement(zeta).set_index(["learner", "baseline"]).loc[("ppo", "idm")]
    assert rows[0][14] == f"{pairs.probability:.2f} [{pairs.ci_low:.2f}, {pairs.ci_high:.2f}]" == "1.00 [1.00, 1.00]"
    assert rows[1][2] == "dqn" and rows[1][8] == "idle" and rows[1][14].startswith("1.00")
    assert main(["--readme", str(readme), "--check"]) == 0
    # A board has no headline of its own, and only the headline is over every board.
    for marker in ("board:zeta:headline", "board:*:ranking"):
        readme.write_text(f"<!-- {marker} -->\n<!-- /board -->\n")
        assert main(["--readme", str(readme)]) == 2
        err = capsys.readouterr().err
        assert "block is over every board" in err and err.count("\n") == 1


def test_the_documentation_pages_are_rewritten_too_and_a_new_board_gets_a_page(tmp_path: Path, capsys) -> None:
    """``--readme`` rewrites the blocks of README.md and of every page under docs/, orders the headline by the
    README and then the navigation of mkdocs.yml, links figures through docs/leaderboards, and writes a page
    docs/boards/<board>.md for a board that no page shows yet."""
    readme = _project(tmp_path, "# x\n\n<!-- board:*:headline -->\n<!-- /board -->\n")
    boards = tmp_path / "leaderboards"
    _fill(boards / "zeta.csv")
    _fill(boards / "alpha.csv")
    _fill(boards / "beta.csv")
    (boards / "zeta_intervals.png").write_bytes(b"png")
    (tmp_path / "docs" / "boards").mkdir(parents=True)
    (tmp_path / "docs" / "leaderboards").symlink_to("../leaderboards")
    page = tmp_path / "docs" / "boards" / "zeta.md"
    page.write_text(
        "# zeta\n\n<!-- board:zeta:ranking:score -->\nstale\n<!-- /board -->\n\n"
        "<!-- board:zeta:figures -->\n<!-- /board -->\n"
    )
    (tmp_path / "docs" / "boards" / "alpha.md").write_text(
        "# alpha\n\n<!-- board:alpha:ranking:score -->\n<!-- /board -->\n"
    )
    (tmp_path / "mkdocs.yml").write_text(
        "nav:\n  - Home: index.md\n  - Boards:\n      - zeta: boards/zeta.md\n      - alpha: boards/alpha.md\n"
    )
    assert main(["--readme", str(readme), "--check"]) == 1
    out = capsys.readouterr().out
    assert f"{page} is not up to date: board:zeta:ranking:score" in out and "page:beta" in out
    assert main(["--readme", str(readme)]) == 0
    text = page.read_text()
    assert "stale" not in text and to_markdown(summarize(read_leaderboard(boards / "zeta.csv"))) in text
    assert "![intervals](../leaderboards/zeta_intervals.png)" in text  # through docs/leaderboards
    new = (tmp_path / "docs" / "boards" / "beta.md").read_text()
    assert new.startswith("# beta (`experiments/beta.yaml`)") and "<!-- board:beta:crossplay -->" in new
    body = readme.read_text().split("\n")
    start = body.index("<!-- board:*:headline -->")
    assert [line.split("|")[1].strip() for line in body[start + 3 : start + 6]] == ["zeta", "alpha", "beta"]
    assert main(["--readme", str(readme), "--check"]) == 0
    page.write_text(page.read_text().replace("<!-- board:zeta:figures -->\n", "<!-- board:zeta:figures -->\nold\n"))
    assert main(["--readme", str(readme), "--check"]) == 1  # a stale docs page alone fails the check


def test_the_zoo_block_lists_the_boards_rows_the_zoo_holds(tmp_path: Path) -> None:
    readme = _project(
        tmp_path,
        "# x\n\n<!-- board:toy:zoo -->\n<!-- /board -->\n\n<!-- board:*:zoo -->\n<!-- /board -->\n\n"
        "<!-- board:other:metrics -->\n<!-- /board -->\n",
    )
    boards = tmp_path / "leaderboards"
    _fill(boards / "toy.csv")
    _fill(boards / "other.csv")
    assert main(["--readme", str(readme)]) == 0
    assert readme.read_text().count("The zoo holds none of") == 2  # no zoo yet: said, with the command
    for board, seed in (("toy", 0), ("toy", 2), ("other", 1)):
        (tmp_path / "zoo" / board / "dqn" / f"s{seed}" / "models").mkdir(parents=True)
    (tmp_path / "zoo" / "toy" / "ppo" / "s0").mkdir(parents=True)  # no models: not an entry
    assert main(["--readme", str(readme)]) == 0
    text = readme.read_text()
    own, every, _ = (text[b.start : b.end] for b in find_blocks(text))
    iqm = summarize(read_leaderboard(boards / "toy.csv")).set_index("algo").loc["dqn"]
    row = f"| toy | `dqn` | none | {iqm.iqm:.2f} [{iqm.iqm_ci_low:.2f}, {iqm.iqm_ci_high:.2f}] (3) | 0, 2 |"
    assert row in own and row in every and "ppo" not in text
    assert "| other |" not in own and "| other | `dqn` | none |" in every and "| 1 | `zoo/other/dqn/README.md`" in every
    assert "`python -m ind_sb3.zoo evaluate toy/dqn --video`" in own
    assert main(["--readme", str(readme), "--check"]) == 0
