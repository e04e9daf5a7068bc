// The tuning lab: a sweep of the session's variants on the server, its heat
// map (trials to converge, λ against the speed change per trial), the
// stiffness estimated along the path, and the recommended λ applied.

import { api, type SweepIn, type SweepOut } from "./api";
import { cellAt, describeCell, drawEstimate, drawHeatmap, edgeNote, type Layout } from "./heatmap";
import { $, say, showError, state } from "./state";

/** The sweep on the heat map, and where its cells are. */
let shown: SweepOut | null = null;
let heatLayout: Layout | null = null;

function showSweep(sw: SweepOut | null): void {
  shown = sw;
  const heatmap = $<HTMLCanvasElement>("heatmap");
  const summary = $("sweep-summary");
  const apply = $<HTMLButtonElement>("apply-lambda");
  apply.hidden = true;
  const estimate = $<HTMLCanvasElement>("estimate");
  const env = sw?.result?.environment;
  drawEstimate(estimate, env?.s_m && env.stiffness_n_m && env.confident ? { s_m: env.s_m, stiffness_n_m: env.stiffness_n_m, confident: env.confident } : null);
  estimate.hidden = !env?.s_m;
  if (!sw || !sw.result) {
    heatLayout = null;
    heatmap.getContext("2d")?.clearRect(0, 0, heatmap.width, heatmap.height);
    summary.textContent = sw?.error ? `sweep ${sw.id} ${sw.status}: ${sw.error}` : "No sweep yet: run one to see where learning converges.";
    return;
  }
  const { report, environment } = sw.result;
  const lambda = state.session?.scenario.learning_rate_m_n ?? null;
  heatLayout = drawHeatmap(heatmap, report, lambda);
  const n = report.nominal;
  const own = n.outcome.trials_to_converge === null ? `${n.outcome.status}, not within ${report.trials} trials` : `converges in ${n.outcome.trials_to_converge} trial(s)`;
  const envText = environment.source === "estimate" && environment.summary
    ? `environment estimated from trials ${environment.trials?.join(", ")}: ke ≈ ${environment.summary.stiffness_median_n_m.toPrecision(3)} N/m, ${Math.round(100 * environment.summary.confident_fraction)} % of the path confident`
    : `environment: ${environment.reason ?? "the session's configured one"}`;
  const c = report.counts;
  summary.textContent =
    `Sweep ${sw.id}: ${c.converged + c.slow + c.oscillating + c.unstable} variants × ${report.trials} trials on ${sw.backend} (${sw.device}) in ${sw.seconds?.toFixed(1)} s — ` +
    `${c.converged} converged, ${c.slow} slow, ${c.oscillating} oscillating, ${c.unstable} unstable. ` +
    `Session λ = ${n.variant.learning_rate_m_n} m/N: ${own}. ` +
    (report.recommended ? `Recommended λ = ${report.recommended.learning_rate_m_n.toPrecision(3)} m/N: ${report.recommended.reason}. ${edgeNote(report.learning_rates_m_n, report.recommended.learning_rate_m_n)}` : "No recommendation. ") +
    envText + ".";
  if (report.recommended && lambda !== report.recommended.learning_rate_m_n) {
    apply.hidden = false;
    apply.textContent = `Apply λ = ${report.recommended.learning_rate_m_n.toPrecision(3)} m/N`;
  }
}

/** Redraws the sweep shown at the canvases' new size. */
export function resizeLab(): void {
  if (shown?.result) showSweep(shown);
}

/** Shows the session's latest sweep, or follows the one running. */
export async function loadLatestSweep(): Promise<void> {
  const s = state.session;
  if (!s) return;
  const all = await api.sweeps(s.id);
  const running = all.find((x) => x.status === "running");
  if (running) return followSweep(s.id, running.id);
  const done = [...all].reverse().find((x) => x.status === "completed") ?? null;
  showSweep(done);
}

async function followSweep(sessionId: number, id: number): Promise<void> {
  const bar = $<HTMLProgressElement>("sweep-progress");
  bar.hidden = false;
  try {
    for (;;) {
      const sw = await api.sweep(sessionId, id);
      bar.value = sw.progress;
      if (sw.status !== "running") {
        if (state.session?.id === sessionId) showSweep(sw);
        say(sw.status === "completed" ? `sweep ${id} done` : `sweep ${id} ${sw.status}: ${sw.error ?? ""}`, sw.status === "completed" ? "info" : "error");
        return;
      }
      $("sweep-summary").textContent = `Sweep ${id} running: ${Math.round(100 * sw.progress)} %`;
      await new Promise((r) => setTimeout(r, 400));
    }
  } finally {
    bar.hidden = true;
  }
}

/** Wires the sweep form, the apply button and the heat map's tooltips. */
export function initLab(reload: (id: number) => Promise<void>): void {
  const heatmap = $<HTMLCanvasElement>("heatmap");
  $("sweep-form").addEventListener("submit", async (e) => {
    e.preventDefault();
    const s = state.session;
    if (!s) return;
    const f = e.target as HTMLFormElement;
    const v = (n: string) => (f.elements.namedItem(n) as HTMLInputElement).value.trim();
    const body: SweepIn = { variants: Number(v("variants")), backend: v("backend") };
    if (v("trials") !== "") body.trials = Number(v("trials"));
    try {
      const sw = await api.startSweep(s.id, body);
      say(`sweep ${sw.id} started`);
      await followSweep(s.id, sw.id);
    } catch (err) {
      showError(err);
    }
  });

  $("apply-lambda").addEventListener("click", async () => {
    const s = state.session;
    const rec = shown?.result?.report.recommended;
    if (!s || !rec) return;
    try {
      await api.patchSession(s.id, { overrides: { learning_rate_m_n: rec.learning_rate_m_n } });
      await reload(s.id);
      showSweep(shown);
      say(`λ set to ${rec.learning_rate_m_n.toPrecision(3)} m/N for the next trials`);
    } catch (err) {
      showError(err);
    }
  });

  heatmap.addEventListener("pointermove", (e) => {
    const r = shown?.result?.report;
    if (!r || !heatLayout) return;
    const b = heatmap.getBoundingClientRect();
    const at = cellAt(r, heatLayout, (e.clientX - b.left) * devicePixelRatio, (e.clientY - b.top) * devicePixelRatio);
    heatmap.title = at ? describeCell(r, at.col, at.row) : "";
  });
}
