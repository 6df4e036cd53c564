"""A report names the per-step files it could not read and keeps the classification of the rest."""

from toy_episodes import toy_episode

from trustcbf_highway.analysis.reports import load_and_report
from trustcbf_highway.analysis.runner import BenchmarkResult, BenchmarkSpec, run_benchmark


def test_a_truncated_step_file_is_named_and_the_others_are_classified(tmp_path):
    spec = BenchmarkSpec(
        scenarios=("toy/merge-v0",), controllers=("trust",), mixes=("mixed",), seeds=(0, 1, 2),
        record_steps=True,
    )  # fmt: skip
    run_benchmark(spec, out_dir=tmp_path, episode_fn=toy_episode, backend="sequential",
                  progress=False)  # fmt: skip
    victim = sorted((tmp_path / "pairs").iterdir())[0]
    data = victim.read_bytes()
    victim.write_bytes(data[: len(data) // 2])  # truncated, e.g. by a full disk
    (tmp_path / "report.md").unlink(missing_ok=True)
    text = load_and_report(tmp_path, plots=False).read_text(encoding="utf-8")
    assert "**1 per-step file(s) could not be read**" in text
    assert f"`pairs/{victim.name}`" in text
    # the classification section is still there, from the two readable episodes
    section = text.split("## Trust classification", 1)[1]
    assert "true \\ predicted" in section
    result = BenchmarkResult.load(tmp_path)
    pairs = result.pairs
    assert list(result.unreadable) == [f"pairs/{victim.name}"]
    assert pairs["episode"].nunique() == 2
