"""``spacemod report``: the paper's figures and one offline HTML page, from a
run directory alone.

RUN/plots/
  fitness.png          best and mean fitness per generation (paper Fig. 7)
  gallery.png          the best body at the first, middle and last generation, with MA (Fig. 6, 11)
  trajectories.png     pursuer and evader around the reference point, first and final best body (Fig. 8)
  training_return.png  the learning curves of the best individuals (Fig. 9)
  training_fuel.png    fuel used per episode while they trained (Fig. 10)
  family_tree.png      the best individual's ancestry from the recorded parents
RUN/report.html        those figures, the best genome, the config and the top individuals

Several runs also give one comparison figure (Fig. 12): runs with the same
label (by default their algorithm) are seeds, drawn as a mean with the spread.
Figures that need trained policies (trajectories, training curves) are left
out, with the reason, for runs made without them.
"""

from __future__ import annotations

import base64
import dataclasses
import html
import json
import warnings
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from spacemod_mjx import canonical, evolve, genome_json, meshes
from spacemod_mjx.config import ALGORITHM_NAMES, MorphologyConfig
from spacemod_mjx.io import atomic_write, atomic_write_text, save_figure

TOP = 10            # rows of the table of individuals
CURVES = 5          # individuals in the training-curve figures


@dataclasses.dataclass
class Run:
    """A run directory as read back: its config, records and populations."""

    path: Path
    cfg: evolve.EvolveConfig
    records: list
    pools: list          # [(generation, [record])] the population after each generation

    @property
    def label(self) -> str:
        return ALGORITHM_NAMES[self.cfg.algo]

    def best(self, generation: int | None = None) -> dict:
        """The fittest record of the population after ``generation`` (default: the last)."""
        pool = self.pools[-1][1] if generation is None else dict(self.pools)[generation]
        return pool[int(np.argmax(evolve.record_fitness(pool)))]

    def policy_dir(self, record: dict) -> Path | None:
        """Where the individual's trained policy is: its own, or (with
        de-duplication) that of the first individual of the same design."""
        own = self.path / "policies" / str(record["id"])
        if (own / "policy.json").is_file():
            return own
        key = canonical.canonical_hash(genome_json.from_json(record["genome"]))
        for r in self.records:
            d = self.path / "policies" / str(r["id"])
            if (d / "policy.json").is_file() and canonical.canonical_hash(genome_json.from_json(r["genome"])) == key:
                return d
        return None


def load(path) -> Run:
    """Read a run directory (evolve.RunError with one line if it is not one)."""
    path = Path(path)
    cfg = evolve.load_config(path, evolve.READABLE_FORMATS)
    records = evolve.read_records(path)
    if not records:
        raise evolve.RunError(f"{path}: no individual has been evaluated yet (generations.jsonl is empty)")
    return Run(path, cfg, records, evolve.population_pools(records, cfg))


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def share_without_thruster(pool: list[dict]) -> float:
    """The fraction of a population's records whose body has no propulsion
    module: bodies that cannot move at all, an optimum a selective search can
    settle on where standing still costs less than trying
    (results/README.md)."""
    return float(np.mean([all(m["type"] != "propulsion" for m in r["genome"]["modules"]) for r in pool]))


def fitness_curves(run: Run) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(generations [G], best [G], mean [G]) of the population's fitness."""
    gens = np.array([g for g, _ in run.pools])
    stats = np.array([evolve.best_and_mean(f) for _, f in evolve.population_history(run.pools)])
    return gens, stats[:, 0], stats[:, 1]


def plot_frameworks(runs: list[Run], path, labels: list[str] | None = None, title: str = "") -> None:
    """Best (solid) and mean (dashed) fitness per generation of several runs on
    one figure (paper Fig. 12). Runs sharing a label are seeds: their mean is
    drawn with a band from the lowest to the highest seed."""
    plt = _plt()
    labels = labels or [r.label for r in runs]
    groups: dict[str, list[Run]] = {}
    for r, lab in zip(runs, labels):
        groups.setdefault(lab, []).append(r)
    fig, ax = plt.subplots(figsize=(6.5, 3.8), dpi=120)
    for k, (lab, members) in enumerate(groups.items()):
        colour = f"C{k}"
        curves = [fitness_curves(r) for r in members]
        # Seeds may have reached different generations: each generation's
        # statistics are over the seeds that reached it.
        n = max(len(c[0]) for c in curves)
        pad = lambda y: np.concatenate([y, np.full(n - len(y), np.nan)])
        gens = np.arange(n)
        best = np.array([pad(c[1]) for c in curves])
        mean = np.array([pad(c[2]) for c in curves])
        seeds = f" ({len(members)} seeds)" if len(members) > 1 else ""
        marker = "o" if n <= 12 else None
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)     # all-NaN columns
            ax.plot(gens, np.nanmean(best, 0), color=colour, marker=marker, ms=3, label=f"{lab} best{seeds}")
            ax.plot(gens, np.nanmean(mean, 0), color=colour, ls="--", marker=marker, ms=3, alpha=0.8,
                    label=f"{lab} mean")
            if len(members) > 1:
                ax.fill_between(gens, np.nanmin(best, 0), np.nanmax(best, 0), color=colour, alpha=0.18, lw=0)
                ax.fill_between(gens, np.nanmin(mean, 0), np.nanmax(mean, 0), color=colour, alpha=0.08, lw=0)
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness (MA)")
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2 if len(groups) > 1 else 1)
    fig.tight_layout()
    save_figure(fig, path)


def gallery_generations(run: Run) -> list[int]:
    """The first, middle and last completed generation (fewer if they coincide)."""
    gens = [g for g, _ in run.pools]
    return sorted({gens[0], gens[len(gens) // 2], gens[-1]})


def plot_gallery(run: Run, path) -> None:
    """The best body after each of :func:`gallery_generations`, labelled with MA."""
    plot_bodies([(f"generation {g}", run.best(g)) for g in gallery_generations(run)], run.cfg.morphology, path)


def plot_bodies(bodies: list[tuple[str, dict]], cfg: MorphologyConfig, path) -> None:
    """Bodies side by side, each captioned with its label, id and MA.
    ``bodies``: (label, generations.jsonl record) pairs."""
    plt = _plt()
    fig = plt.figure(figsize=(3.4 * len(bodies), 3.8), dpi=120)
    for k, (label, r) in enumerate(bodies):
        scene = meshes.body_scene(genome_json.from_json(r["genome"]), cfg)
        ma = "failed" if r["fitness"] is None else f"MA {r['fitness']:.1f}"
        meshes.draw(fig.add_subplot(1, len(bodies), k + 1, projection="3d"), scene,
                    f"{label}: #{r['id']}, {ma}", legend=k == 0)
    fig.subplots_adjust(0, 0, 1, 0.92, wspace=0.02)
    save_figure(fig, path)


def episodes(policy_dir: Path) -> Callable[[int], object]:
    """seed -> one episode (render.Track) of a trained policy on its own body
    and env, compiled once for all the seeds it flies."""
    import jax

    from spacemod_mjx import policy_io, render
    from spacemod_mjx.envs import pursuit

    g, configs, act = policy_io.load_policy(policy_dir)
    env = pursuit.for_genome(configs["env"], g, configs["task"], configs["physics"], configs["morphology"])
    fly = render.tracker(env, lambda s: act(s.obs))
    return lambda seed: fly(jax.random.PRNGKey(seed))


def episode(policy_dir: Path, seed: int):
    """One episode of a trained policy on its own body and env: render.Track."""
    return episodes(policy_dir)(seed)


def first_capture(fly: Callable[[int], object], seeds: Iterable[int]) -> int | None:
    """The first of ``seeds`` whose episode ``fly(seed)`` (a render.Track)
    captures the evader in; None if none does."""
    return next((s for s in seeds if fly(s).success), None)


def save_tracks(tracks: list[tuple[str, object]], path) -> None:
    """The episodes behind a trajectory figure, as npz (label_k, <field>_k arrays)."""
    arrays = {}
    for k, (label, tr) in enumerate(tracks):
        arrays[f"label_{k}"] = np.array(label)
        for f in dataclasses.fields(tr):
            arrays[f"{f.name}_{k}"] = np.asarray(getattr(tr, f.name))
    def write(tmp):
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
    atomic_write(path, write)


def load_tracks(path) -> list[tuple[str, object]]:
    """What save_tracks wrote: (label, render.Track) pairs."""
    from spacemod_mjx import render

    with np.load(path) as z:
        n = sum(1 for name in z.files if name.startswith("label_"))
        out = []
        for k in range(n):
            kw = {f.name: z[f"{f.name}_{k}"] for f in dataclasses.fields(render.Track)}
            kw["success"], kw["tank"] = bool(kw["success"]), float(kw["tank"])
            out.append((str(z[f"label_{k}"]), render.Track(**kw)))
    return out


def plot_trajectories(rows: list[tuple[str, list[tuple[str, object]]]], path) -> None:
    """Pursuer and evader positions relative to the reference point (paper
    Fig. 8), one row per (title, tracks): a 3-D view and the orbit plane
    (along-track against radial), km. ``tracks``: (label, render.Track)
    pairs of one env; the same seed gives them the same start."""
    plt = _plt()
    fig = plt.figure(figsize=(11, 4.6 * len(rows)), dpi=120)
    for r, (title, tracks) in enumerate(rows):
        ax3 = fig.add_subplot(len(rows), 2, 2 * r + 1, projection="3d")
        ax2 = fig.add_subplot(len(rows), 2, 2 * r + 2)
        _draw_tracks(ax3, ax2, tracks)
        ax2.set_title(title, fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)


def _draw_tracks(ax3, ax2, tracks) -> None:
    for k, (label, tr) in enumerate(tracks):
        p, e = tr.pursuer / 1e3, tr.evader / 1e3
        colour = f"C{k}"
        end = f"captured at {tr.time[-1]:.0f} s" if tr.success else f"not captured by {tr.time[-1]:.0f} s"
        ax3.plot(p[:, 1], p[:, 0], p[:, 2], color=colour, label=f"pursuer, {label}")
        ax2.plot(p[:, 1], p[:, 0], color=colour, label=f"pursuer, {label} ({end}, {tr.fuel[-1]:.2f} kg)")
        ax2.plot(p[-1, 1], p[-1, 0], "o" if tr.success else "x", color=colour)
        ax3.plot(e[:, 1], e[:, 0], e[:, 2], color="0.3", ls=":", lw=1.2)
        ax2.plot(e[:, 1], e[:, 0], color="0.3", ls=":", lw=1.2, label="evader" if k == 0 else None)
    p0 = tracks[0][1].pursuer[0] / 1e3
    e0 = tracks[0][1].evader[0] / 1e3
    ax2.plot(p0[1], p0[0], "k^", ms=6, label="start")
    ax2.plot(e0[1], e0[0], "k^", ms=6)
    ax2.plot(0, 0, "k+", ms=8, label="reference point")
    ax3.set_xlabel("along-track (km)")
    ax3.set_ylabel("radial (km)")
    ax3.set_zlabel("normal (km)")
    ax2.set_xlabel("along-track (km)")
    ax2.set_ylabel("radial (km)")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7, loc="best")
    ax2.set_aspect("equal", adjustable="datalim")


def _curve(policy_dir: Path | None) -> dict | None:
    if policy_dir is None or not (policy_dir / "curve.json").is_file():
        return None
    try:
        raw = json.loads((policy_dir / "curve.json").read_text(encoding="utf-8"))
        return {k: np.array([np.nan if x is None else x for x in v], np.float64) for k, v in raw.items()}
    except (json.JSONDecodeError, TypeError, ValueError, AttributeError):
        return None


def top_records(run: Run, n: int) -> list[dict]:
    """The n fittest individuals of the whole run, best first (each design once)."""
    order = np.argsort(-evolve.record_fitness(run.records), kind="stable")
    out, seen = [], set()
    for i in order:
        r = run.records[int(i)]
        key = canonical.canonical_hash(genome_json.from_json(r["genome"]))
        if key not in seen:
            seen.add(key)
            out.append(r)
        if len(out) == n:
            break
    return out


def plot_training(run: Run, quantity: str, path, ylabel: str) -> bool:
    """One curve.json quantity against env steps for the best individuals;
    False (nothing written) if none of them has a learning curve."""
    plt = _plt()
    per_update = run.cfg.ppo.steps_per_update
    fig, ax = plt.subplots(figsize=(6.5, 3.8), dpi=120)
    drawn = 0
    for k, r in enumerate(top_records(run, CURVES)):
        c = _curve(run.policy_dir(r))
        if c is None or quantity not in c:
            continue
        y = c[quantity]
        x = (np.arange(len(y)) + 1) * per_update
        ok = np.isfinite(y)
        fit = "failed" if r["fitness"] is None else f"MA {r['fitness']:.1f}"
        ax.plot(x[ok], y[ok], color=f"C{k}", lw=1.8 if k == 0 else 1.0, ms=3,
                marker="o" if ok.sum() <= 20 else None,
                label=f"#{r['id']} (generation {r['generation']}, {fit})")
        drawn += 1
    if not drawn:
        plt.close(fig)
        return False
    ax.set_xlabel("env steps per body")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
    return True


def ancestry(run: Run, ident: int) -> dict[int, dict]:
    """The individual and all its recorded ancestors, by id."""
    by_id = {r["id"]: r for r in run.records}
    out, todo = {}, [ident]
    while todo:
        i = todo.pop()
        if i in out or i not in by_id:
            continue
        out[i] = by_id[i]
        todo.extend(by_id[i]["parents"])
    return out


def plot_family_tree(run: Run, path) -> None:
    """The best individual's ancestry: one row per generation, an arrow from
    each parent to its child, nodes coloured by fitness."""
    plt = _plt()
    best = run.best()
    tree = ancestry(run, best["id"])
    rows: dict[int, list[int]] = {}
    for i, r in sorted(tree.items()):
        rows.setdefault(r["generation"], []).append(i)
    xy = {}
    for g, ids in rows.items():
        for k, i in enumerate(ids):
            xy[i] = ((k + 0.5) / len(ids), -g)
    widest = max(len(v) for v in rows.values())
    fig, ax = plt.subplots(figsize=(max(5.0, 0.9 * widest + 1.5), max(3.0, 0.55 * len(rows) + 1.2)), dpi=120)
    for i, r in tree.items():
        for p in r["parents"]:
            if p in xy:
                ax.annotate("", xy=xy[i], xytext=xy[p],
                            arrowprops=dict(arrowstyle="->", color="0.55", lw=0.8, shrinkA=7, shrinkB=7))
    ids = list(tree)
    fit = np.array([np.nan if tree[i]["fitness"] is None else tree[i]["fitness"] for i in ids])
    pts = ax.scatter([xy[i][0] for i in ids], [xy[i][1] for i in ids], c=fit, cmap="viridis", s=150,
                     edgecolors=["red" if i == best["id"] else "k" for i in ids], linewidths=1.0, zorder=3)
    if len(ids) <= 60:
        for i in ids:
            ax.annotate(f"#{i}", xy[i], textcoords="offset points", xytext=(9, 3), fontsize=7)
    fig.colorbar(pts, ax=ax, label="fitness (MA)")
    gens = sorted(rows)
    ax.set_yticks([-g for g in gens], [str(g) for g in gens])
    ax.set_ylabel("generation")
    ax.set_xticks([])
    ax.set_xlim(0, 1)
    ax.set_title(f"ancestry of #{best['id']} (red), {len(ids)} individuals", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)


# -- the page --------------------------------------------------------------------

def _img(path: Path, caption: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return (f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(caption)}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def _num(x, fmt="{:.2f}") -> str:
    return "–" if x is None else fmt.format(x)


def _table(records: list[dict]) -> str:
    head = ("id", "generation", "parents", "modules", "MA", "F", "success", "fuel (kg)", "f_s", "f_c", "f_m")
    rows = []
    for r in records:
        cells = (r["id"], r["generation"], ", ".join(map(str, r["parents"])) or "–", len(r["genome"]["modules"]), _num(r["fitness"], "{:.1f}"),
                 _num(r["F"], "{:.1f}"), _num(r["success_rate"]), _num(r["fuel_used"]), _num(r["f_s"]),
                 _num(r["f_c"]), _num(r["f_m"]))
        rows.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in cells) + "</tr>")
    return ("<table><tr>" + "".join(f"<th>{h}</th>" for h in head) + "</tr>" + "".join(rows) + "</table>")


_STYLE = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
figure{margin:1.5em 0}img{max-width:100%}figcaption{color:#555;font-size:90%}
table{border-collapse:collapse;font-size:90%}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}
pre{background:#f6f6f6;padding:1em;overflow:auto;font-size:85%}.note{color:#a60}"""


def write_html(run: Run, figures: list[tuple[Path, str]], notes: list[str]) -> Path:
    """RUN/report.html: one self-contained page (images inlined, no external assets)."""
    best = run.best()
    gens, best_f, mean_f = fitness_curves(run)
    cfg = run.cfg
    summary = (f"{cfg.algo} on {cfg.env}, seed {cfg.seed}: generation {gens[-1]} of {cfg.generations}, "
               f"{len(run.records)} individuals evaluated, P = {cfg.population}, G = {cfg.children}, "
               f"{cfg.ppo.total_steps:,} PPO steps per body. Best fitness {best_f[0]:.1f} → {best_f[-1]:.1f}, "
               f"mean {mean_f[0]:.1f} → {mean_f[-1]:.1f}.")
    body = [f"<h1>spacemod run: {html.escape(run.path.name)}</h1>", f"<p>{html.escape(summary)}</p>"]
    body += [f'<p class="note">{html.escape(n)}</p>' for n in notes]
    body += [_img(p, c) for p, c in figures]
    body += ["<h2>Top individuals</h2>", _table(top_records(run, TOP))]
    body += [f"<h2>Best body: #{best['id']} (generation {best['generation']})</h2>",
             f"<pre>{html.escape(json.dumps(best['genome'], indent=1))}</pre>",
             "<h2>Configuration</h2>",
             f"<pre>{html.escape((run.path / 'config.json').read_text(encoding='utf-8'))}</pre>"]
    page = (f"<!doctype html><html><head><meta charset='utf-8'><title>spacemod run {html.escape(run.path.name)}"
            f"</title><style>{_STYLE}</style></head><body>{''.join(body)}</body></html>")
    out = run.path / "report.html"
    atomic_write_text(out, page)
    return out


def report(run: Run, seed: int = 0, trajectories: bool = True,
           log: Callable[[str], None] = print) -> list[Path]:
    """Write every figure of ``run`` into RUN/plots/ and RUN/report.html; returns their paths."""
    plots = run.path / "plots"
    plots.mkdir(exist_ok=True)
    figures, notes = [], []

    evolve.plot_fitness(run.path, evolve.population_history(run.pools))
    figures.append((plots / "fitness.png", "Best and mean fitness of the population per generation (paper Fig. 7)."))
    plot_gallery(run, plots / "gallery.png")
    figures.append((plots / "gallery.png", "The best body at the first, middle and last generation (paper Fig. 6, 11)."))

    if trajectories:
        first, last = run.best(run.pools[0][0]), run.best()
        dirs = [(f"generation {run.pools[0][0]} best #{first['id']}", run.policy_dir(first)),
                (f"final best #{last['id']}", run.policy_dir(last))]
        if first["id"] == last["id"]:
            dirs = dirs[1:]
        notes += [f"No trajectory for the {lab}: it has no saved policy in policies/." for lab, d in dirs if d is None]
        dirs = [(lab, d) for lab, d in dirs if d is not None]
        if dirs:
            log(f"report: flying {len(dirs)} episode(s) for the trajectories (seed {seed})")
            tracks = [(lab, episode(d, seed)) for lab, d in dirs]
            save_tracks(tracks, plots / "trajectories.npz")
            plot_trajectories([(f"{run.cfg.env}, episode seed {seed}", tracks)], plots / "trajectories.png")
            figures.append((plots / "trajectories.png",
                            "Pursuer (solid) and evader (dotted) relative to the free-flying reference point "
                            "on the evader's orbit, first and final best body, same start (paper Fig. 8)."))
    for name, quantity, ylabel, caption in (
            ("training_return.png", "mean_return", "mean episode return",
             "Training return of the best individuals (paper Fig. 9)."),
            ("training_fuel.png", "fuel_used", "fuel used per episode (kg)",
             "Fuel used per finished episode while the best individuals trained (paper Fig. 10).")):
        if plot_training(run, quantity, plots / name, ylabel):
            figures.append((plots / name, caption))
        else:
            notes.append(f"No {name[:-4].replace('_', ' ')} figure: no learning curve (curve.json) was saved "
                         "for the best individuals.")
    plot_family_tree(run, plots / "family_tree.png")
    figures.append((plots / "family_tree.png", "Ancestry of the best individual, from the recorded parents."))
    page = write_html(run, figures, notes)
    return [p for p, _ in figures] + [page]
