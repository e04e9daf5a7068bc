// The tuner: how the session's robot was identified from a trial (its
// delay and lag, with the measured and modelled position on a plot), the
// parameters it recommends beside the current ones, and Apply (a change in
// the history, undoable). The session's `tuning` says whether it advises,
// applies by itself (auto) or stays off.

import uPlot from "uplot";
import { api, type RealisedImpedance, type Tuning, type TuningReport } from "./api";
import { $, say, showError, state } from "./state";
import { unsetMeaning } from "./unset";

let plot: uPlot | null = null;
let shown: Tuning | null = null;

/** What the tuner's fields are called on the page. */
const NAMES: Record<string, string> = {
  learning_rate_m_n: "λ (m/N)",
  "impedance.damping_n_s_m": "c (N·s/m)",
  "robustness.learning_lead_s": "lead (s)",
  "robustness.in_trial_feedback": "in-trial share",
  "robustness.force_deadband_n": "deadband (N)",
  "robustness.gain_decay_after_trials": "gain decay after",
  "robustness.force_tare_s": "tare (s)",
};

const value = (field: string, v: unknown): string =>
  v === null || v === undefined ? (unsetMeaning(field)?.words ?? "off") : typeof v === "number" ? String(Number(v.toPrecision(4))) : String(v);

/** The share the error falls by the fifth trial judged (or the last), in per cent. */
function fall(errors: number[]): string {
  const k = Math.min(4, errors.length - 1);
  return k > 0 && errors[0] > 0 ? `the error falls ${Math.round(100 * (1 - errors[k] / errors[0]))} % in ${k + 1} trials` : "–";
}

/** The identified response in words. */
function describe(r: TuningReport): string {
  const resp = r.identified.response;
  const lag = resp.lag.order === "none" ? "no lag" : resp.lag.order === "first" ? `a ${ms(resp.lag.tau_s)} lag` : `a ${ms((resp.lag.tau1_s ?? 0) + (resp.lag.tau2_s ?? 0))} second-order lag`;
  const law = r.identified.law === "force" ? " Its impedance gives way to the measured force (not the force error)." : "";
  return `The robot answers ${ms(resp.delay_s)} late with ${lag} (the model explains ${(100 * resp.explained).toFixed(2)} % of its motion); its force sensor's noise ${r.identified.noise_n.toFixed(2)} N as read (after the sensor's own filter, where it has one)${r.identified.bias_n === null || !r.identified.bias_note ? "" : `, ${r.identified.bias_note}`}.${law}${impedance(r.identified.impedance)}`;
}

/** The impedance the robot realises, in words: against the session's, as the tuner models it. */
function impedance(z: RealisedImpedance | null | undefined): string {
  if (!z) return "";
  if (z.status === "not_identified") return ` Its impedance: ${z.reason}.`;
  const num = (v: number) => Number(v.toPrecision(3));
  const times = (s: number) => `${s.toFixed(2)}×`;
  const k = `a stiffness of ${num(z.impedance.stiffness_n_m)} N/m (${times(z.stiffness_scale)} the session's)`;
  const shape = z.shape_told
    ? `, a damping of ${num(z.impedance.damping_n_s_m)} N·s/m (${times(z.damping_scale)}) and a mass of ${num(z.impedance.mass_kg)} kg (${times(z.mass_scale)})`
    : `; its damping and mass cannot be told: ${num(z.impedance.damping_n_s_m)} N·s/m and ${num(z.impedance.mass_kg)} kg are assumed`;
  return ` It realises ${k}${shape}; ${z.material ? "the tuner models the robot with it, and with the session's (a candidate must be safe on both)" : "within 20 % of the session's, which the tuner keeps"}.`;
}

/** The trials a tuning judged its candidates over, each at its planned pace. */
function over(r: TuningReport): string {
  const j = r.judged ?? { from_trial: 1, trials: r.current?.true_error_n.length ?? 8 };
  // Counted as the pace counts them: learning trials since the reset (a
  // demonstration or an identification between them is not one).
  return `over learning trials ${j.from_trial}–${j.from_trial + j.trials - 1} since the reset, at their planned paces`;
}

function ms(s: number | undefined): string {
  return `${Math.round(1000 * (s ?? 0))} ms`;
}

function drawTrace(r: TuningReport | null): void {
  const el = $("tuning-plot");
  el.hidden = !r;
  if (!r) return;
  const data: uPlot.AlignedData = [r.trace.t_s, r.trace.measured_m, r.trace.modelled_m];
  const width = Math.max(240, Math.floor(el.getBoundingClientRect().width || 320));
  if (!plot) {
    plot = new uPlot(
      {
        width, height: 130,
        scales: { x: { time: false } },
        series: [{ label: "t (s)" }, { label: "position measured", stroke: "#2c3e50", width: 1.5 }, { label: "modelled", stroke: "#e67e22", width: 1.5, dash: [5, 3] }],
        axes: [{ label: "t (s)", size: 30, labelSize: 14 }, { label: "offset (m)", size: 58, labelSize: 14 }],
      },
      data,
      el,
    );
  } else {
    plot.setSize({ width, height: 130 });
    plot.setData(data);
  }
}

function showTuning(t: Tuning | null): void {
  shown = t;
  const summary = $("tuning-summary");
  const table = $<HTMLTableElement>("tuning-changes");
  const apply = $<HTMLButtonElement>("tuning-apply");
  const mode = state.session?.scenario.tuning ?? "advise";
  $<HTMLSelectElement>("tuning-mode").value = mode;
  table.hidden = true;
  apply.hidden = true;
  document.body.dataset.tuning = t?.status ?? "none";
  const r = t?.status === "ready" || t?.status === "unchanged" ? (t.report ?? null) : null;
  drawTrace(r);
  // In auto, until a tuning has found parameters for the robot, its trials
  // learn between trials only (the server's rule: tuning::robot_unknown).
  const teaches = (state.session?.scenario.desired_force_n ?? []).every((f) => f.kind === "constant" && f.value === 0);
  const tared = teaches ? " A teaching session's sensor is tared at each trial's start meanwhile, so that no bias nobody knows is learned into the path." : "";
  const cautious = mode === "auto" ? ` Until then the trials learn between trials only: the force does not feed back within a trial, so a delay nobody knows yet cannot set it ringing.${tared}` : "";
  if (!t) {
    summary.textContent = mode === "off" ? "Tuning is off: the parameters are a person's." : `After the first completed trial the tuner identifies the robot and recommends parameters for it; Identify the robot… runs a short identification trial for it first (nothing learned).${cautious}`;
    return;
  }
  if (t.status === "running") {
    summary.textContent = `The tuner is identifying the robot from trial ${t.trial} and simulating candidates on its model…`;
    return;
  }
  if (!r) {
    summary.textContent = `Trial ${t.trial}: ${t.status}${t.reason ? ` — ${t.reason}` : ""}.${cautious}`;
    return;
  }
  if (r.unchanged) {
    summary.textContent = `Re-checked after trial ${t.trial}: ${describe(r)} As at trial ${r.unchanged.since_trial}, and the next trials go at paces judged then (${over(r)}): the parameters stay.`;
    return;
  }
  const rec = r.recommended;
  const current = `current parameters on the model: ${r.current ? fall(r.current.true_error_n) : "–"}`;
  const applied = t.applied_by ? ` Applied by ${t.applied_by}.` : "";
  summary.textContent = `From trial ${t.trial}: ${describe(r)} ` +
    (rec ? `Recommended (${r.candidates} candidates, each on the model and four 30 % off, ${over(r)}): ${fall(rec.true_error_n)}; ${current}.` : `No candidate learned on every model without ringing or a limit (${over(r)}); ${current}.`) + applied;
  const body = table.tBodies[0];
  body.replaceChildren();
  for (const c of r.changes) {
    const row = body.insertRow();
    row.insertCell().textContent = NAMES[c.field] ?? c.field;
    row.insertCell().textContent = value(c.field, c.from);
    row.insertCell().textContent = value(c.field, c.to);
  }
  table.hidden = r.changes.length === 0;
  // Applied, the columns are what was and what is now.
  const [, was, to] = table.tHead!.rows[0].cells;
  was.textContent = t.applied_by ? "before" : "now";
  to.textContent = t.applied_by ? "applied" : "recommended";
  apply.hidden = !rec || r.changes.length === 0 || !!t.applied_by;
}

/** Shows the session's latest tuning. */
export async function loadTuning(): Promise<void> {
  const s = state.session;
  if (!s) return;
  // The tuner tunes from a trial: before the first there is nothing to
  // ask for (the server's answer would be a 404). A trial started here or
  // elsewhere is listed at once, so a tuning after it is asked for.
  if (state.trials.length === 0) {
    showTuning(null);
    return;
  }
  try {
    showTuning(await api.tuning(s.id));
  } catch (e) {
    // None yet: said so.
    if ((e as { status?: number }).status === 404) showTuning(null);
    else throw e;
  }
}

/** Redraws the plot at its new width. */
export function resizeTuner(): void {
  if (shown) showTuning(shown);
}

/** Wires the mode, Apply and "tune now". */
export function initTuner(reload: (id: number) => Promise<void>): void {
  $("tuning-mode").addEventListener("change", async (e) => {
    const s = state.session;
    if (!s) return;
    const tuning = (e.target as HTMLSelectElement).value;
    try {
      await api.patchSession(s.id, { overrides: { tuning } });
      await reload(s.id);
      say(`tuning ${tuning}`);
    } catch (err) {
      showError(err);
    }
  });
  $("tuning-apply").addEventListener("click", async () => {
    const s = state.session;
    if (!s || !shown) return;
    try {
      await api.applyTuning(s.id);
      await reload(s.id);
      say(`the tuner's recommendation from trial ${shown.trial} applied: Undo takes it back`);
    } catch (err) {
      showError(err);
    }
  });
  $("tuning-run").addEventListener("click", async () => {
    const s = state.session;
    if (!s) return;
    try {
      showTuning(await api.startTuning(s.id));
    } catch (err) {
      showError(err);
    }
  });
}
