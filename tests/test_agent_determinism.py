"""Per-episode rows are reproducible: one episode twice, alone or after others in the same
run, and over HTTP while other episodes hit the same service at once (so the localizer's
batcher has company), gives byte-identical JSON lines."""

from __future__ import annotations

import threading
from collections.abc import Callable

import pytest

from tests.conftest import last_line_per_hash_seed
from thinkbot.agent.ablations import get_ablation
from thinkbot.agent.episodes import EvalEpisode, gridhome_episodes
from thinkbot.agent.evaluation import evaluate
from thinkbot.cli.service_runner import in_process, local_server
from thinkbot.client import RetryPolicy, ThinkBotClient

# GridHome valid_seen episodes that ask /localize several times each.
PICKED = (3, 5, 10)


def run_at_once(target: Callable[[int], None], n: int) -> None:
    """``target(0)`` .. ``target(n - 1)``, each on its own thread, all started before any
    is joined: the requests they send reach the service together."""
    threads = [threading.Thread(target=target, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()


def _episodes() -> list[EvalEpisode]:
    return [next(gridhome_episodes("valid_seen", 1, start=i)) for i in PICKED]


def _line(client: ThinkBotClient, episode: EvalEpisode) -> str:
    (rec,) = evaluate(client, get_ablation("full"), [episode])
    return rec.row.line()


@pytest.mark.slow
def test_an_episode_gives_the_same_row_alone_twice_in_a_batch_and_over_http() -> None:
    eps = _episodes()
    target = eps[-1]
    with in_process() as client:
        alone = _line(client, target)
        again = _line(client, target)
        after_others = evaluate(client, get_ablation("full"), eps)[-1].row.line()
    assert '"localize_calls":0' not in alone, "pick an episode that uses the localizer"
    assert again == alone
    assert after_others == alone

    with local_server() as (url, _):
        lines: dict[int, str] = {}

        def run(i: int) -> None:
            with ThinkBotClient(url) as c:
                lines[i] = _line(c, eps[i])

        # The other episodes run at the same time against the same service.
        run_at_once(run, len(eps))
    assert lines[len(eps) - 1] == alone


def test_text_features_do_not_depend_on_the_other_texts_of_a_call() -> None:
    """Padded beside a longer text, BERT's features of "go" change in the last bits."""
    from thinkbot.models.localizer.text import TextEncoder

    alone = TextEncoder().encode(["go to the fridge"])[0]
    together = TextEncoder().encode(
        ["go to the fridge", "pick up the butter knife from the left side of the counter"]
    )[0]
    assert alone.shape == together.shape
    assert bool((alone == together).all()), float((alone - together).abs().max())


@pytest.mark.slow
def test_a_localize_answer_does_not_depend_on_concurrent_requests() -> None:
    """The same /localize request, alone and among seven others sent at once, gets the
    same bytes back (the batcher must not stack maps whose results then differ)."""
    from thinkbot.client.schema import LocalizeRequest, ObjectClass

    eps = _episodes()
    from thinkbot.agent.mapper import Mapper
    from thinkbot.sim.perception import observe

    requests = []
    for ep in eps:
        mapper = Mapper(ep.state.scene.width, ep.state.scene.height)
        mapper.update(observe(ep.state))
        for text, cls in (("pick up the mug", "Mug"), ("open the fridge", "Fridge")):
            requests.append(
                LocalizeRequest(
                    map=mapper.semantic_map(), text=text, target=ObjectClass(cls), top_k=20
                )
            )
    probe = requests[0]

    def answer(c: ThinkBotClient, r: LocalizeRequest) -> str:
        got = c.localize(r)
        return got.model_dump_json(include={"heatmap", "best", "top_k", "uncertainty"})

    with local_server() as (url, client):
        alone = answer(client, probe)
        for _ in range(3):
            out: dict[int, str] = {}
            barrier = threading.Barrier(len(requests))

            def send(
                i: int, out: dict[int, str] = out, barrier: threading.Barrier = barrier
            ) -> None:
                # Sixteen at once fill the localizer's queue on a loaded machine (it sheds
                # with 503 overloaded, at load 7 and up); like a robot's client, these wait
                # each paced Retry-After-Ms and try again until answered, so the assertion
                # is about the answers, not about the machine's load.
                with ThinkBotClient(url, retry=RetryPolicy(max_retries=20)) as c:
                    barrier.wait()
                    out[i] = answer(c, requests[i])

            run_at_once(send, len(requests))
            assert out[0] == alone


@pytest.mark.slow
def test_an_episode_gives_the_same_row_under_any_string_hash_seed() -> None:
    """Each process (a Ray worker, a rerun) hashes strings with its own seed, so nothing the
    agent decides may follow a set's iteration order. GridHome valid_seen episode 5, under
    the earlier window search policy, closed three containers it opened in vain; in hash
    order its path was 136, 146 or 152 steps depending on PYTHONHASHSEED (0, 3, 1). Under
    the look policy (the default) it opened none of them and took 39 steps. The lengths are
    those of the localizer weights retrained on 2026-12-25 (88 and 52; 68 and 40 with the
    first weights at b1f6e89, after the search's choice after the first container in vain,
    b80ca92, and the completer's reading rules of 2026-12-21 had changed the walk): the
    heat decides the walk, and the test holds that every seed gives one row."""
    for policy, path_len in (("window", 88), ("look", 52)):
        script = (
            f"import thinkbot.agent.executor as ex; ex.SEARCH_POLICY = {policy!r}\n"
            "from thinkbot.agent.ablations import get_ablation; "
            "from thinkbot.agent.episodes import gridhome_episodes; "
            "from thinkbot.agent.evaluation import evaluate; "
            "from thinkbot.cli.service_runner import in_process\n"
            "with in_process() as c:\n"
            "    ep = next(gridhome_episodes('valid_seen', 1, start=5))\n"
            "    print(evaluate(c, get_ablation('full'), [ep])[0].row.line())"
        )
        lines = last_line_per_hash_seed(script, ("0", "3"))
        assert len(lines) == 1, lines
        assert f'"path_len":{path_len}' in lines.pop(), policy
