"""The Rerun view of a run, one definition for the replay (`analysis.replay`) and the live view
(`pbrl.viz.live`): entity paths, how a metric and an eval episode are drawn, and the blueprint.

Entities:
    metrics/mean_best8, metrics/loss, metrics/accuracy, metrics/preference_rate
        scalars, one row per generation, on the timelines `generation`, `training_episodes` and
        `episode` (the index of the generation's last episode); the plots open on the whole run.
        Opened on the `step` timeline, the blueprint puts first a plot of `eval/gen<G>/ep0/return`,
        the return so far along each drawn generation's top eval episode
    eval/gen<G>/ep<i>
        eval episode i (0 = the highest-ranked policy) of generation G, one row per step on `step`:
        Pendulum-xy: a line strip from the pivot to the bob and the bob, from [cos θ, sin θ], drawn
            as gymnasium renders it (bob at (-sin θ, cos θ), y up; Rerun's 2-D y points down); four
            pendulums per row, 2.5 apart;
        Copy Memory: observation and action traces up to the step (larger values higher)
    preferences
        a text entry per preference
"""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from pbrl.tasks.registry import BUILTIN
from pbrl.viz import viewer_gym

APP_ID = "pbrl"
WINDOW = 50  # generations over which `preference_rate` counts episodes and preferences
SERIES = {  # entity -> (analysis.metrics column, name, colour)
    "metrics/mean_best8": ("mean_best8", "mean-of-best-8 return", (230, 120, 20)),
    "metrics/loss": ("loss", "training loss", (200, 40, 40)),
    "metrics/accuracy": ("accuracy", "fresh preference accuracy", (40, 120, 200)),
    "metrics/preference_rate": (
        "rate_window",
        f"training episodes per preference (last {WINDOW} generations)",
        (60, 160, 60),
    ),
}
PENDULUM_SPACING = 2.5
PER_ROW = 4  # pendulums per row, so that eight fill a panel instead of shrinking into one line
TRACE_SPACING = 1.5


def recording_id(task: str, condition: str, seed) -> str:
    return f"{task}-{condition}-seed{seed}"


def episode_entity(generation: int, slot: int) -> str:
    return f"eval/gen{generation:05d}/ep{slot}"


def series_styles(rec: rr.RecordingStream, entities) -> None:
    """The static line style (name, colour) of each metric entity."""
    for entity in entities:
        _, name, colour = SERIES[entity]
        rec.log(entity, rr.SeriesLines(colors=[colour], names=[name]), static=True)


def send_scalars(rec: rr.RecordingStream, entity: str, generation, training_episodes, episode, values) -> None:
    """Rows of one metric: generation, training_episodes, episode (N,) int; values (N,) float."""
    generation = np.asarray(generation)
    rec.send_columns(
        entity,
        indexes=[
            rr.TimeColumn("generation", sequence=generation),
            rr.TimeColumn("training_episodes", sequence=np.asarray(training_episodes)),
            rr.TimeColumn("episode", sequence=np.asarray(episode)),
        ],
        columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)),
    )


def send_episode(
    rec: rr.RecordingStream,
    task: str,
    generation: int,
    slot: int,
    obs: np.ndarray,
    act: np.ndarray,
    episode: int,
    true_return: float,
    rewards: np.ndarray | None = None,
) -> None:
    """One eval episode, a row per step. obs (T, obs_dim), act (T, act_dim); rewards (T,) (drawn for
    generic gymnasium tasks, `pbrl.viz.viewer_gym`)."""
    steps = obs.shape[0]
    entity = episode_entity(generation, slot)
    indexes = [
        rr.TimeColumn("step", sequence=np.arange(steps)),
        rr.TimeColumn("generation", sequence=np.full(steps, generation)),
        rr.TimeColumn("episode", sequence=np.full(steps, int(episode))),
    ]
    label = f"episode {episode}: return {true_return:.4g}"
    if task not in BUILTIN:
        viewer_gym.send_episode(rec, entity, indexes, obs, act, rewards)
        return
    if rewards is not None:  # the return so far along the episode: what a plot shows on the `step` timeline
        rec.log(f"{entity}/return", rr.SeriesLines(names=[f"gen {generation} ep {slot}"]), static=True)
        rec.send_columns(
            f"{entity}/return",
            indexes=indexes,
            columns=rr.Scalars.columns(scalars=np.cumsum(rewards, dtype=np.float64)),
        )
    if task == "pendulum_xy":
        x0, y0 = (slot % PER_ROW) * PENDULUM_SPACING, (slot // PER_ROW) * PENDULUM_SPACING
        cos, sin = obs[:, 0].astype(np.float64), obs[:, 1].astype(np.float64)
        strips = np.zeros((steps, 2, 2))
        strips[:, 0] = (x0, y0)
        strips[:, 1, 0] = x0 - sin
        strips[:, 1, 1] = y0 - cos
        rec.log(
            entity,
            rr.LineStrips2D.from_fields(radii=[0.04], colors=[(90, 140, 220)], labels=[label], show_labels=False),
            static=True,
        )
        rec.send_columns(entity, indexes=indexes, columns=rr.LineStrips2D.columns(strips=list(strips)))
        rec.log(f"{entity}/bob", rr.Points2D.from_fields(radii=[0.12], colors=[(230, 120, 20)]), static=True)
        rec.send_columns(f"{entity}/bob", indexes=indexes, columns=rr.Points2D.columns(positions=strips[:, 1, :]))
    else:
        y0 = slot * TRACE_SPACING
        t = np.arange(steps, dtype=np.float64)
        for name, values, colour in (("observation", obs[:, 0], (90, 140, 220)), ("action", act[:, 0], (230, 120, 20))):
            trace = np.stack([t, y0 - values.astype(np.float64)], axis=1)  # (T, 2); y points down
            text = f"{name}, {label}" if name == "observation" else name
            rec.log(
                f"{entity}/{name}",
                rr.LineStrips2D.from_fields(radii=[0.03], colors=[colour], labels=[text], show_labels=False),
                static=True,
            )
            # The strip at step t holds the trace up to t, so the `step` timeline draws it growing.
            rec.send_columns(
                f"{entity}/{name}",
                indexes=indexes,
                columns=rr.LineStrips2D.columns(strips=[trace[: k + 1] for k in range(steps)]),
            )


def blueprint(
    task: str,
    generations: list[int],
    series: list[str],
    timeline: str,
    steps: int = 200,
    n_eval: int = 8,
    last_generation: int | None = None,
    active: int | None = None,
) -> rrb.Blueprint:
    """Metric plots on the left, opened on the whole run (generations 0..last_generation); one tab per
    drawn generation (n_eval episodes of `steps` steps; the tab of generation `active`, default the
    newest, is shown) and the preference log on the right."""
    last = max(generations[-1] if generations else 0, last_generation or 0)
    kwargs = {}
    if timeline == "generation":
        # The x axis spans the whole run (0..last), not the viewer's default window around the cursor.
        kwargs["axis_x"] = rrb.TimeAxis(
            view_range=rrb.TimeRange(
                start=rrb.TimeRangeBoundary.absolute(seq=0), end=rrb.TimeRangeBoundary.absolute(seq=last)
            )
        )
    plots = [
        rrb.TimeSeriesView(origin=e, name=SERIES[e][1], plot_legend=rrb.PlotLegend(visible=False), **kwargs)
        for e in series
    ]
    if timeline == "step" and task in BUILTIN:
        # The metrics live on the generation timelines; on `step` the plot that means something is the
        # return so far along the drawn eval episodes (the top policy's of each drawn generation).
        plots.insert(
            0,
            rrb.TimeSeriesView(
                origin="eval",
                contents=[f"+ eval/gen{g:05d}/ep0/return" for g in generations],
                name="return so far, eval episode 0 of each drawn generation",
            ),
        )
    tabs = []
    for g in generations:
        origin = f"eval/gen{g:05d}"
        if task not in BUILTIN:
            tabs.append(viewer_gym.tab(origin, f"generation {g}"))
            continue
        if task == "pendulum_xy":
            rows = -(-n_eval // PER_ROW)
            bounds = rrb.VisualBounds2D(
                x_range=[-1.3, (min(n_eval, PER_ROW) - 1) * PENDULUM_SPACING + 1.3],
                y_range=[-1.3, (rows - 1) * PENDULUM_SPACING + 1.3],
            )
        else:
            bounds = rrb.VisualBounds2D(x_range=[-0.5, steps - 0.5], y_range=[-1.5, n_eval * TRACE_SPACING])
        tabs.append(rrb.Spatial2DView(origin=origin, name=f"generation {g}", visual_bounds=bounds))
    shown = len(tabs) - 1 if active is None or active not in generations else generations.index(active)
    right = [rrb.Tabs(*tabs, active_tab=shown, name="eval episodes")] if tabs else []
    right.append(rrb.TextLogView(origin="preferences", name="preferences"))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(*plots, name="metrics") if plots else rrb.TextLogView(origin="preferences"),
            rrb.Vertical(*right, row_shares=[3, 1][: len(right)]),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(timeline=timeline),
        collapse_panels=False,
    )
