// The session shown: the session list, its trials (start, stop, the live
// stream), the robot's state, the trials with their figures and replay,
// accept and reset, the export form; the empty state without a session.

import { api, ApiError, knownVersion, toApiError, whenStale, type Accepted, type Change, type Robot, type Sample, type Samples, type Session, type Trial } from "./api";
import { ask } from "./ask";
import { chartClear, chartReplay, chartSample, chartSampleCount, chartTrialStarted, showBars } from "./charts";
import { loadLatestSweep } from "./lab";
import { loadTuning } from "./tuner";
import { LiveClient, type LiveMessage } from "./live";
import { formatForce } from "./bars";
import { renderParamsForm } from "./params";
import { EXPORT_FIELDS, changedBy, describeFields, describeJointTiming, describeReach, exportFileName, exportQuery, exportUses, plainMessage, reachQuery, unreachable } from "./requests";
import { $, alarm, desired, errorText, path, say, showError, state } from "./state";
import { renderObstacleList } from "./obstacles";
import { permitted } from "./roles";
import { linkView, robotActivity, robotsAtAGlance, robotState } from "./robot";
import { draw, fit, renderTrialToggles } from "./workspace";
import { profilePoints } from "./geometry";

/** The session list: each with its name, robot and trials (sessions of one preset are told apart). */
async function renderSessionList(): Promise<Session[]> {
  const [sessions, robots] = await Promise.all([api.sessions(), api.robots()]);
  const sel = $<HTMLSelectElement>("session-select");
  const shown = String(wanted ?? state.session?.id ?? sel.value);
  sel.innerHTML = "";
  for (const s of sessions) {
    const o = document.createElement("option");
    o.value = String(s.id);
    // Name, robot and trials: sessions of one preset are told apart.
    const robot = robots.find((r) => r.id === s.robot_id)?.name ?? `robot ${s.robot_id}`;
    // The preset it came from (its scenario's name), where the name does not say it.
    const from = s.world?.name ?? "";
    const preset = from !== "" && !s.name.startsWith(from) ? ` · ${from}` : "";
    o.textContent = `${s.name}${preset} · ${robot} · ${s.trials} trial${s.trials === 1 ? "" : "s"}${s.status === "archived" ? " (archived)" : ""}`;
    o.dataset.name = s.name;
    sel.append(o);
  }
  if (sessions.some((x) => String(x.id) === shown)) sel.value = shown;
  return sessions;
}

/** Fills the session list and shows `select`, the one shown, or the latest. */
export async function loadSessions(select?: number): Promise<void> {
  const sessions = await renderSessionList();
  const sel = $<HTMLSelectElement>("session-select");

  // The session asked for, the one shown, the one in the URL (a reload),
  // else the newest.
  const fromUrl = Number(new URLSearchParams(location.search).get("session"));
  const inUrl = sessions.some((s) => s.id === fromUrl) ? fromUrl : undefined;
  const id = select ?? state.session?.id ?? inUrl ?? sessions[sessions.length - 1]?.id;
  if (id !== undefined) {
    sel.value = String(id);
    // A session just created is a new page: Back returns to the one before.
    if (select !== undefined && state.session && select !== state.session.id) {
      const url = new URL(location.href);
      url.searchParams.set("session", String(select));
      history.pushState(null, "", url);
    }
    await loadSession(id, true);
  } else {
    renderEmpty();
  }
}

/** A trial started and its first sample has not come yet (a real robot on its way to the start). */
let awaitingFirstSample = false;

/** No session yet: nothing to start, and the page says how to begin. */
function renderEmpty(): void {
  $("empty").hidden = false;
  document.body.classList.add("no-session");
  for (const b of ["start", "demo", "identify", "accept", "reset", "undo", "params-apply"]) $<HTMLButtonElement>(b).disabled = true;
  $("session-select").parentElement!.hidden = true;
  $("start-hint").textContent = "No session yet: create one with New session… (N) to start a trial.";
  $("start").title = "Create a session first (New session…)";
  renderRobot();
}


/** The robot's chips in the header: its name and kind, its driver, its state. */
export function renderRobot(): void {
  const r = state.robot;
  const name = $("robot-name");
  const link = $("robot-link");
  const st = $("robot-state");
  if (!r || !state.session) {
    // No session's robot: every robot at a glance, and what Stop would stop.
    const glance = robotsAtAGlance(state.session ? [] : robots);
    name.textContent = glance.name;
    link.textContent = "–";
    link.dataset.state = "none";
    st.textContent = glance.text;
    st.dataset.state = glance.state;
    st.title = glance.why;
    const busy = $<HTMLAnchorElement>("robot-busy");
    const first = glance.busy.length > 0 ? robots[glance.busy[0]] : null;
    busy.hidden = first === null;
    busy.textContent = robotActivity(first, null).text;
    busy.title = first ? `${glance.why}: open that session (Stop stops it from here too)` : "";
    if (first?.running) busy.href = `?session=${first.running.session_id}`;
    if (!state.session) {
      const stopBtn = $<HTMLButtonElement>("stop");
      stopBtn.disabled = glance.busy.length === 0;
      stopBtn.title = stopBtn.disabled ? "Nothing runs on any robot" : `Stop: ${glance.why} (Escape)`;
    }
    return;
  }
  name.textContent = `${r.name} (${r.kind})`;
  // Only a simulated robot can be pushed from the browser.
  document.getElementById("push-hint")?.toggleAttribute("hidden", !r.simulated);
  const l = state.session.limits_in_force;
  name.title = `limits in force: force ${l.force_n?.value} N, speed ${l.speed_m_s?.value} m/s, reference step ${l.reference_step_m?.value} m, off the path ${l.deviation_m?.value} m`;
  if (!r.driven_here) {
    // In a fleet: another cell's server drives it.
    link.textContent = r.driven_by ? `driven by ${r.driven_by.split(" (")[0]}` : "not on this server";
    link.dataset.state = "elsewhere";
    link.title = r.driven_by
      ? `Another server of the fleet drives this robot: ${r.driven_by}. Its trials start there; here they are watched.`
      : "No server drives this robot now (its cell's server is not running).";
  } else {
    const view = linkView(r);
    link.textContent = view.text;
    link.dataset.state = view.state;
    link.title = view.title;
  }
  // The robot's own latest trial, whatever session it was of: a robot
  // stopped from another session's page holds on this one's too.
  const ended = r.last_trial;
  const counting = state.trials.filter((t) => t.epoch === state.session!.epoch && t.status !== "running");
  const last = ended
    ? { number: ended.trial, status: ended.status as Trial["status"], abort_reason: ended.abort_reason ?? null, of: ended.session_id === state.session.id ? undefined : ended.session_name }
    : counting[counting.length - 1];
  const act = robotActivity(r, state.session.id);
  const rs = robotState(state.running !== null || act.busy, last);
  st.textContent = rs.text;
  st.dataset.state = rs.state;
  st.title = rs.why;
  // Busy in another session: which, with a way there.
  const busy = $<HTMLAnchorElement>("robot-busy");
  busy.hidden = !(act.busy && !act.here);
  busy.textContent = act.busy && !act.here ? act.text : "";
  busy.title = act.busy && !act.here ? `The robot runs ${act.what}: open that session (Stop stops it from here too)` : "";
  if (r.running) busy.href = `?session=${r.running.session_id}`;
}

/** Whether Stop has something to stop: the robot runs a trial (of any session), driven here or by another server of the fleet (then the stop is asked of it through the database). */
function robotBusy(): boolean {
  const r = state.robot;
  return state.running !== null || (r !== null && r.running != null);
}

/** Every robot as last asked: what the header shows, and Stop stops, where no session is shown. */
let robots: Robot[] = [];

/** The robot's driver may connect or drop at any time: asked every 2 s (every robot, where no session is shown). */
async function pollRobot(): Promise<void> {
  const s = state.session;
  robots = await api.robots();
  if (!s) {
    if (!state.session) renderRobot();
    return;
  }
  const r = robots.find((x) => x.id === s.robot_id) ?? null;
  if (state.session?.id !== s.id) return;
  state.robot = r;
  renderRobot();
  renderControls();
  settleStop();
}

/** A stop asked of the robot and not yet seen done: the status line says "stopping" until it is. */
let stopping: { session: number; trial: number; what: string } | null = null;

/** Once the stopped trial is over, the status line says so (its own session's end says it from the live stream). */
function settleStop(): void {
  const asked = stopping;
  if (!asked) return;
  const r = state.robot;
  const own = asked.session === state.session?.id;
  const still = own ? state.running === asked.trial : r?.running?.session_id === asked.session && r.running.trial === asked.trial;
  if (still) return;
  stopping = null;
  if (!own) say(`${asked.what} stopped: the robot holds`);
}

/** After a stop: the robot asked again every 250 ms for 10 s, until the trial is seen to end. */
function followStop(): void {
  let left = 40;
  const tick = () => {
    if (!stopping || left-- <= 0) return;
    pollRobot()
      .catch(() => {})
      .finally(() => setTimeout(tick, 250));
  };
  setTimeout(tick, 250);
}

/** Loads a session, its trials and profiles; another one gets a new live socket. */
/** The session the latest `loadSession` was asked for: an older load that ends later gives way. */
let wanted: number | null = null;

export async function loadSession(id: number, refit = false): Promise<void> {
  wanted = id;
  const session = await api.session(id);
  const robots = await api.robots();
  if (wanted !== id) return;
  const changed = state.session?.id !== id;
  state.session = session;
  state.robot = robots.find((r) => r.id === state.session!.robot_id) ?? null;
  state.robotSimulated = state.robot?.simulated ?? true;
  $("empty").hidden = true;
  document.body.classList.remove("no-session");
  $("session-select").parentElement!.hidden = false;
  if (changed) {
    state.profiles.clear();
    state.hidden.clear();
    state.replay = null;
    state.live = null;
    state.trail = [];
    state.mark = null;
    state.held = null;
    state.unreachable = null;
    $("export-error").textContent = "";
    chartClear(path()?.length);
    // Another session: its controls from the top (Start in sight), the page too.
    document.querySelector(".panel.side")?.scrollTo({ top: 0 });
    window.scrollTo({ top: 0 });
    // The session in the URL: a reload or a shared link opens it again.
    const url = new URL(location.href);
    if (url.searchParams.get("session") !== String(id)) {
      url.searchParams.set("session", String(id));
      history.replaceState(null, "", url);
    }
    state.link?.close();
    let wasDown = false;
    state.link = new LiveClient(`/api/v1/sessions/${id}/live?rate_hz=1000`, onLive, (up) => {
      if (!up) say("the server is not answering: reconnecting…", "error");
      else if (state.running === null) say("connected");
      // Back after a restart: what happened meanwhile is in the database.
      if (up && wasDown && state.session) loadSession(state.session.id).catch(showError);
      wasDown = !up;
    });
  }
  await loadTrials();
  if (wanted !== id) return;
  if (changed) {
    // The last trial's force on the charts, as it was when it ended; or
    // the trial running now, from its start.
    const last = [...state.trials].reverse().find((t) => t.status !== "running" && t.samples > 0);
    if (state.running !== null) {
      const n = state.running;
      say(`trial ${n} running: joined it, every sample from its start`);
      joinRunningTrial(id, n).catch(showError);
    } else if (last) await replayTrial(last.number, true).catch(showError);
  }
  if (refit || changed) fit();
  if (changed) loadLatestSweep().catch(showError);
  // Whether the tuner works now decides whether Start is offered (auto).
  loadTuning().then(renderControls).catch(showError);
  draw();
}

async function loadTrials(): Promise<void> {
  const s = state.session;
  if (!s) return;
  state.trials = await api.trials(s.id);
  for (const t of state.trials) {
    if (t.discarded_at) state.profiles.delete(t.number);
    else if (t.status === "completed" && t.kind === "learning" && t.epoch === s.epoch && !state.profiles.has(t.number)) {
      try {
        state.profiles.set(t.number, await api.profile(s.id, t.number));
      } catch {
        /* a trial without a profile */
      }
    }
  }
  const accepted = await api.accepted(s.id);
  state.accepted = accepted.length ? accepted[accepted.length - 1].path.profiles : null;
  state.running = state.trials.find((t) => t.status === "running")?.number ?? null;
  renderTrials(accepted);
}

function renderTrials(accepted: Accepted[]): void {
  const s = state.session!;
  const current = state.trials.filter((t) => t.epoch === s.epoch && t.kind === "learning" && !t.discarded_at && t.mean_abs_force_error_n != null);
  showBars(current.map((t) => ({ label: String(t.number), value: t.mean_abs_force_error_n!, aborted: t.status !== "completed" && t.status !== "running" })), s.accept_threshold_n);
  const last = state.trials[state.trials.length - 1];
  // Suggested until the path it suggests is accepted.
  const acceptedLast = accepted[accepted.length - 1]?.trial_number ?? -1;
  // An archived session offers no accept (it is kept as it is).
  $("suggest").hidden = !(last && last.suggest_accept && last.epoch === s.epoch && acceptedLast < last.number && s.status === "active");
  renderTrialToggles();
  renderObstacleList(s.obstacles);
  renderHistory(s, accepted);
  renderParams(s);
  renderParamsForm(s);
  renderLastChange(s).catch(showError);
  renderRobot();
  renderControls();
}

/** The trial buttons: what may be started now, and why not. */
function renderControls(): void {
  const s = state.session;
  if (!s) return;
  const r = state.robot;
  const elsewhere = r && !r.driven_here ? (r.driven_by ? r.driven_by.split(" (")[0] : "") : null;
  const act = robotActivity(r, s.id);
  const blocked = elsewhere !== null
    ? (elsewhere ? `the robot is driven by ${elsewhere}: its trials start there; here they are watched, and Stop stops them` : "no server drives this robot now")
    : state.running !== null ? "a trial is running: stop it first (Escape)"
    : act.busy && !act.here ? `the robot runs ${act.what}: stop it (Escape) or wait for its end`
    // In auto the next trial waits for the tuner (the server's rule: 409 tuning_running).
    : s.scenario.tuning === "auto" && document.body.dataset.tuning === "running" ? "the tuner is working on the last trial's data: the next trial can start once it is done"
    : s.status !== "active" ? "the session is archived: kept as it is (Make active again to run trials or change it)"
    : "";
  // A real robot that does not answer takes no trial; its session may
  // still be reset (that touches only the learned path).
  const silent = r && !r.simulated && !r.connected ? `${linkView(r).text}: a trial starts once it answers` : "";
  for (const b of ["start", "demo", "identify"]) $<HTMLButtonElement>(b).disabled = (blocked || silent) !== "";
  $<HTMLButtonElement>("reset").disabled = blocked !== "";
  // Not while one of its trials runs (the server refuses it: trial_running).
  $<HTMLButtonElement>("archive").disabled = s.status !== "active" || state.running !== null || (act.busy && act.here);
  // A path to accept: a completed learning trial since the last reset.
  const learned = state.trials.some((t) => t.epoch === s.epoch && t.kind === "learning" && t.status === "completed" && !t.discarded_at);
  const archived = s.status !== "active";
  $("archived-row").hidden = !archived;
  // Kept as it is: no obstacle drawn, no tuning asked for.
  for (const b of document.querySelectorAll<HTMLButtonElement>('[data-tool="rectangle"], [data-tool="circle"], #add-obstacle, #tuning-run')) b.disabled = archived;
  $<HTMLButtonElement>("accept").disabled = state.running !== null || !learned || archived;
  $("accept").title = archived ? "The session is archived: make it active again first" : !learned ? "Nothing learned to accept yet: run a learning trial first" : state.running !== null ? "Between trials only" : "Keep the learned path as a version to export (A)";
  $("start").title = blocked || silent || "Start a learning trial (S)";
  $("start-hint").textContent = blocked || silent;
  const stopBtn = $<HTMLButtonElement>("stop");
  stopBtn.disabled = !robotBusy();
  stopBtn.title = stopBtn.disabled
    ? "Nothing runs on the robot"
    : elsewhere ? `Stop the robot: ${elsewhere} drives it and is asked through the database; it holds within 300 ms (Escape). Not an emergency stop: that is the cell's own.`
    : act.busy && !act.here ? `Stop the robot: it runs ${act.what} (Escape)` : "Stop the robot's trial (Escape)";
}

/** A robot's placement and force dead band where its kind has them (a Franka arm: how it is driven), for the parameters panel. */
function armRows(r: Robot | null): [string, string][] {
  if (!r || !("force_deadband_n" in (r.options as object))) return [];
  const p = r.placement;
  const at = p
    ? `path at (${p.translation_m.map((v) => v.toFixed(3)).join(", ")}) m, turned (${p.rotation_rpy_rad.map((v) => v.toFixed(3)).join(", ")}) rad in the arm's base frame`
    : "each path centred 45 cm in front of the arm, 35 cm up, its normal up";
  return [["arm", `${at}; force dead band ${r.force_deadband_n ?? "–"} N`]];
}

/** The robot, the session's learner and robustness parameters and the limits in force. */
function renderParams(s: Session): void {
  const sc = s.scenario;
  const r = sc.robustness ?? {};
  const l = s.limits_in_force;
  // Four significant digits: a tuned value (a damping for a damping ratio) is no longer than that is meaningful.
  const n = (v: number) => String(Number(v.toPrecision(4)));
  const off = (v: number | null | undefined, unit: string) => (v == null ? "off" : `${n(v)} ${unit}`);
  // A simulated robot's own ceiling is no limit of a real one's kind.
  const sim = state.robot ? state.robot.simulated : state.robotSimulated;
  const lim = (v: number | null | undefined, unit: string) => (v == null ? "–" : sim && v >= 1000 ? "no limit (simulated)" : `${v} ${unit}`);
  const rate = l.reference_rate ? `${l.reference_rate.speed_m_s} m/s, ${l.reference_rate.accel_m_s2} m/s²` : "none";
  const rows: [string, string][] = [
    // The link's reason in words, not only in a tooltip (a tablet has no hover).
    ["robot", state.robot ? `${state.robot.name} (${state.robot.kind}), ${linkView(state.robot).text}${state.robot.simulated ? "" : `: ${linkView(state.robot).title}`}` : "–"],
    ...armRows(state.robot),
    ["λ", `${n(sc.learning_rate_m_n)} m/N`],
    ["impedance", sc.impedance ? `m ${n(sc.impedance.mass_kg)} kg, c ${n(sc.impedance.damping_n_s_m)} N·s/m, k ${n(sc.impedance.stiffness_n_m)} N/m` : "–"],
    ["robustness", `Q-filter ${off(r.q_filter_m, "m")}, change per trial ${off(r.max_change_per_trial_m, "m")}, deadband ${off(r.force_deadband_n, "N")}, soft start ${off(r.soft_start_m, "m")}, in-trial feedback ${r.in_trial_feedback == null ? "1 (the paper's)" : n(r.in_trial_feedback)}, lead ${off(r.learning_lead_s, "s")}, tare ${off(r.force_tare_s, "s")}, gain decay after ${r.gain_decay_after_trials == null ? "off" : `${r.gain_decay_after_trials} trials`}`],
    ["limits in force", `force ${lim(l.force_n?.value, "N")}, speed ${lim(l.speed_m_s?.value, "m/s")}, reference step ${lim(l.reference_step_m?.value, "m")}, off the path ${lim(l.deviation_m?.value, "m")}, reference rate ${rate}`],
    ["accept below", `${s.accept_threshold_n} N`],
  ];
  const dl = $("session-params");
  dl.innerHTML = "";
  for (const [k, v] of rows) {
    const dt = document.createElement("dt");
    dt.textContent = k;
    const dd = document.createElement("dd");
    dd.textContent = v;
    dl.append(dt, dd);
  }
}

/** A change in words. */
export function describeChange(c: Change): string {
  const w = c.what;
  if (w.changed) {
    const by = changedBy(w.by);
    return `${by ? `${by}: ` : ""}${describeFields(w.fields, w.changed)}`;
  }
  if (w.added !== undefined) return `added obstacle ${w.added}`;
  if (w.moved !== undefined) return `moved obstacle ${w.moved}`;
  if (w.removed !== undefined) return `removed obstacle ${w.removed}`;
  return c.kind;
}

/** The latest change that can still be undone, next to the Undo button; the change history under it. */
async function renderLastChange(s: Session): Promise<void> {
  const all = await api.changes(s.id);
  const open = all.filter((c) => !c.undone);
  const last = open[open.length - 1];
  $("last-change").textContent = last ? `last: ${describeChange(last)} (${open.length} to undo)` : "nothing to undo";
  $<HTMLButtonElement>("undo").disabled = !last || state.running !== null;
  const list = $("changes");
  list.innerHTML = "";
  for (const c of [...all].reverse().slice(0, 20)) {
    const li = document.createElement("li");
    li.textContent = `${new Date(c.at).toLocaleTimeString()} — ${describeChange(c)}${c.undone ? " (undone)" : ""}`;
    if (c.undone) li.className = "discarded";
    list.append(li);
  }
  if (all.length === 0) list.innerHTML = "<li>no change yet</li>";
}

/** Undoes the latest parameter or obstacle change. */
async function undoChange(): Promise<void> {
  const s = state.session;
  if (!s) return;
  try {
    const u = await api.undo(s.id);
    say(`undone: ${describeChange(u.undone)}`);
    await loadSession(s.id);
  } catch (err) {
    showError(err);
  }
}

/** Discards trial `n`, the latest that counts: the next trial learns on from the path before it. */
async function discardTrial(n: number): Promise<void> {
  const s = state.session;
  if (!s) return;
  try {
    await api.discardTrial(s.id, n);
    say(`trial ${n} discarded: it stays in the history, and the next trial learns on from the path before it`);
    await loadSession(s.id);
  } catch (err) {
    showError(err);
  }
}

/** Every trial with a replay button (the latest that counts: discard too), then the accepted paths. */
function renderHistory(s: Session, accepted: Accepted[]): void {
  const hist = $("history");
  // The newest trial stays in sight: a list read at its end (or grown)
  // is scrolled to it, one scrolled up to an older trial stays there.
  const atEnd = hist.scrollTop + hist.clientHeight >= hist.scrollHeight - 4;
  const grew = hist.dataset.trials !== `${s.id}:${state.trials.length}`;
  hist.innerHTML = "";
  const counting = state.trials.filter((t) => t.epoch === s.epoch && !t.discarded_at && t.status !== "running");
  const latest = counting.length > 0 && state.running === null ? counting[counting.length - 1].number : null;
  for (const t of state.trials) {
    const li = document.createElement("li");
    const f = t.mean_abs_force_error_n;
    li.textContent = `#${t.number} ${t.kind} — ${t.status}${t.abort_reason ? `: ${t.abort_reason}` : ""}${f != null ? ` — mean |ef| ${f.toPrecision(3)} N` : ""}${t.epoch < s.epoch ? " (before a reset)" : ""}${t.discarded_at ? " (discarded)" : ""}`;
    li.title = "mean |ef|: the force error as the learner took it (after its tare and dead band); measured: |f − fd| as the sensor gave it";
    if (t.discarded_at) li.className = "discarded";
    const profile = state.profiles.get(t.number);
    if (profile) li.append(sparkline(profile.profiles[0].values));
    const figs = document.createElement("span");
    figs.className = "figs";
    const parts = [
      t.rms_force_error_n != null ? `rms ${formatForce(t.rms_force_error_n)} N` : "",
      t.max_abs_force_error_n != null ? `max ${formatForce(t.max_abs_force_error_n)} N` : "",
      // The measured figure beside the learner's, where they differ (a tare, a dead band).
      t.measured_mean_abs_force_error_n != null && f != null && Math.abs(t.measured_mean_abs_force_error_n - f) > 5e-4 ? `measured ${formatForce(t.measured_mean_abs_force_error_n)} N` : "",
      // Before the sensor: known only to a simulation.
      t.true_mean_abs_force_error_n != null && t.measured_mean_abs_force_error_n != null && Math.abs(t.true_mean_abs_force_error_n - t.measured_mean_abs_force_error_n) > 5e-4 ? `true ${formatForce(t.true_mean_abs_force_error_n)} N (simulation only)` : "",
      t.rms_path_error_m != null ? `path rms ${(t.rms_path_error_m * 1000).toFixed(1)} mm` : "",
      t.speed_m_s != null ? `${t.speed_m_s.toFixed(3)} m/s` : "",
      t.status === "running" ? "" : `${t.samples} samples`,
      t.deadline_misses ? `${t.deadline_misses} late tick${t.deadline_misses === 1 ? "" : "s"}` : "",
    ].filter(Boolean);
    figs.textContent = parts.join(" · ");
    li.append(figs);
    // A running trial's count is known once it ends: what came so far,
    // counted as it comes.
    if (t.status === "running") {
      const live = document.createElement("span");
      // Its separator from the figures before it, kept for each update.
      live.dataset.liveCount = figs.textContent ? " · " : "";
      live.textContent = live.dataset.liveCount + liveCount();
      li.append(live);
    }
    const replay = document.createElement("button");
    replay.type = "button";
    replay.textContent = "replay";
    replay.setAttribute("aria-label", `replay trial ${t.number}`);
    replay.addEventListener("click", () => replayTrial(t.number));
    li.append(" ", replay);
    if (t.number === latest) {
      const discard = document.createElement("button");
      discard.type = "button";
      discard.textContent = "discard";
      discard.title = "Forget what this trial learned (it stays in the history)";
      discard.setAttribute("aria-label", `discard trial ${t.number}`);
      discard.dataset.needs = "operator";
      discard.addEventListener("click", () => discardTrial(t.number));
      li.append(" ", discard);
    }
    hist.append(li);
  }
  for (const a of accepted) {
    const li = document.createElement("li");
    li.textContent = `accepted path v${a.version}${a.name ? ` “${a.name}”` : ""} (trial ${a.trial_number ?? "–"}), ${a.created_at}${a.comment ? ` — ${a.comment}` : ""}`;
    li.className = "accepted";
    hist.append(li);
  }
  hist.dataset.trials = `${s.id}:${state.trials.length}`;
  if (atEnd || grew) hist.scrollTop = hist.scrollHeight;
}

/** A learned path's offset along s, as a small line (the trial's shape at a glance). */
function sparkline(values: number[]): HTMLCanvasElement {
  const c = document.createElement("canvas");
  c.className = "spark";
  c.width = 90 * devicePixelRatio;
  c.height = 18 * devicePixelRatio;
  c.title = "The learned path's offset from the nominal along s";
  const g = c.getContext("2d");
  if (!g || values.length < 2) return c;
  let lo = Math.min(0, ...values);
  let hi = Math.max(0, ...values);
  if (hi - lo < 1e-9) { lo -= 1; hi += 1; }
  const step = Math.max(1, Math.floor(values.length / 90));
  g.strokeStyle = "#2980b9";
  g.lineWidth = devicePixelRatio;
  g.beginPath();
  for (let i = 0; i < values.length; i += step) {
    const x = (i / (values.length - 1)) * c.width;
    const y = c.height - 1 - ((values[i] - lo) / (hi - lo)) * (c.height - 2);
    if (i === 0) g.moveTo(x, y);
    else g.lineTo(x, y);
  }
  g.stroke();
  return c;
}

async function replayTrial(n: number, quiet = false): Promise<void> {
  const s = state.session;
  if (!s) return;
  // The trial before it, faint behind it (as a live trial has its predecessor).
  const before = state.trials.filter((t) => t.number < n && t.status !== "running" && t.samples > 0).at(-1);
  const [d, previous] = await Promise.all([api.samples(s.id, n), before ? api.samples(s.id, before.number).catch(() => null) : Promise.resolve(null)]);
  // Another session shown meanwhile: its charts are its own.
  if (state.session?.id !== s.id) return;
  chartReplay(d, previous);
  const p = path();
  if (p) {
    const step = Math.max(1, Math.floor(d.count / 4000));
    state.replay = [];
    for (let i = 0; i < d.count; i += step) state.replay.push(p.at(d.s_m[i], d.x_m[i]));
    document.body.dataset.replayPoints = String(state.replay.length);
  }
  draw();
  if (!quiet) say(`replaying trial ${n}: its force on the charts, its path in black on the workspace; scrub it under the charts`);
}

/** The samples of the live trial on the charts and the trail. */
function drawSamples(samples: Sample[]): void {
  const p = path();
  // The trail keeps a point every 0.3 mm: its line stays short at 1 kHz.
  let last = state.trail[state.trail.length - 1];
  for (const smp of samples) {
    chartSample(smp.t_s, smp.s_m, smp.x_m, smp.f_n, smp.ef_n, desired(smp.s_m));
    state.live = { s: smp.s_m, x: smp.x_m, f: smp.f_n };
    if (p) {
      const q = p.at(smp.s_m, smp.x_m);
      if (!last || Math.abs(q[0] - last[0]) + Math.abs(q[1] - last[1]) > 3e-4) {
        state.trail.push(q);
        last = q;
      }
    }
  }
  document.body.dataset.trailPoints = String(state.trail.length);
  document.body.dataset.chartSamples = String(chartSampleCount());
}

/** A trial that was running when the page loaded: its live samples wait here until the stored ones are drawn. */
let joining: { trial: number; buffered: Sample[]; firstLive: number | null } | null = null;

/**
 * Joins trial `n`, running since before the page loaded: draws every
 * sample stored so far, then the live ones from where they end, with no
 * gap. The stored ones are asked for again until they reach the first live
 * sample (the server commits in batches), for at most 3 s.
 */
async function joinRunningTrial(sessionId: number, n: number): Promise<void> {
  joining = { trial: n, buffered: [], firstLive: null };
  chartTrialStarted();
  state.trail = [];
  let stored: Samples | null = null;
  const until = performance.now() + 3000;
  for (;;) {
    // The first live batch says where the stored ones must reach.
    if (joining.firstLive === null && performance.now() < until - 2500) {
      await new Promise((r) => setTimeout(r, 100));
      continue;
    }
    stored = await api.samples(sessionId, n);
    const end = stored.count > 0 ? stored.t_s[stored.count - 1] : -Infinity;
    const first = joining.firstLive;
    if (state.session?.id !== sessionId || state.running !== n || first === null || end >= first - 0.005 || performance.now() > until) break;
    await new Promise((r) => setTimeout(r, 150));
  }
  const held = joining;
  joining = null;
  if (state.session?.id !== sessionId) return;
  const firstLive = held.firstLive ?? Infinity;
  // Each stored sample from the columns (every column but the count).
  const columns = Object.keys(stored).filter((k) => k !== "count") as (keyof Sample)[];
  const table = stored as unknown as Record<keyof Sample, (number | null)[]>;
  const before: Sample[] = [];
  for (let i = 0; i < stored.count; i++) {
    if (stored.t_s[i] >= firstLive - 1e-9) break;
    before.push(Object.fromEntries(columns.map((k) => [k, table[k][i]])) as unknown as Sample);
  }
  drawSamples([...before, ...held.buffered]);
  state.redraw = true;
}

/** A message of the session's live stream. */
export function onLive(m: LiveMessage): void {
  switch (m.type) {
    case "trial_started":
      state.running = m.trial;
      runningKind = m.kind;
      state.trip = null;
      state.held = null;
      state.replay = null;
      state.trail = [];
      state.mark = null;
      $("alert").hidden = true;
      $("suggest").hidden = true;
      chartTrialStarted();
      renderRobot();
      // Started elsewhere (another tab, a script): no Start offered from
      // now, and the trial's row in the list at once.
      renderControls();
      listStarted(m.trial);
      // A real robot first moves to the start pose and reads its force
      // bias at rest: the person beside it is told to keep off until then.
      say(state.robot && !state.robot.simulated
        ? `${trialName(m.trial)}: to its start, then its force bias: hands off`
        : `${trialName(m.trial)} running`);
      awaitingFirstSample = true;
      break;
    case "samples":
      if (joining && joining.trial === m.trial) {
        // Joining a trial already running (a reload): held until what is
        // stored before them is drawn.
        joining.buffered.push(...m.samples);
        joining.firstLive ??= m.samples[0]?.t_s ?? null;
        break;
      }
      drawSamples(m.samples);
      const counted = document.querySelector<HTMLElement>("#history [data-live-count]");
      if (counted) counted.textContent = (counted.dataset.liveCount ?? "") + liveCount();
      if (awaitingFirstSample && m.samples.length > 0) {
        awaitingFirstSample = false;
        say(`${state.running === null ? "trial" : trialName(state.running)} running: along the path`);
      }
      // For the browser tests: how much the live view has received.
      document.body.dataset.liveSamples = String(Number(document.body.dataset.liveSamples ?? 0) + m.samples.length);
      break;
    case "trial_ended": {
      state.running = null;
      if (stopping?.session === state.session?.id && stopping?.trial === m.trial.number) stopping = null;
      awaitingFirstSample = false;
      const t = m.trial;
      if (t.status !== "completed") {
        say(`trial ${t.number} ${t.status}: ${t.abort_reason ?? ""}`, "error");
        const lost = t.abort_reason?.startsWith("link lost") ? "The robot link was lost. " : "";
        alarm(`${lost}Trial ${t.number} was ${t.status}: ${t.abort_reason ?? "no reason given"}. The robot holds.`);
        const p = path();
        if (p && state.live && t.abort_reason?.includes("limit")) state.trip = p.at(state.live.s, state.live.x);
      } else if (t.kind === "demonstration") {
        say(`demonstration ${t.number} done: the path it traced is drawn in black`);
      } else if (t.kind === "identification") {
        say(`identification ${t.number} done: nothing learned${tuningMode() === "off" ? " (tuning is off: Tune from the latest trial identifies the robot from it)" : "; the tuner identifies the robot from it"}`);
      } else {
        say(`trial ${t.number} done: mean |ef| ${t.mean_abs_force_error_n?.toPrecision(3)} N`);
      }
      // Stopped short: the robot holds where it was (drawn there).
      state.held = t.status !== "completed" && state.live ? { s: state.live.s, x: state.live.x } : null;
      state.live = null;
      renderSessionList().catch(() => {});
      // Its path is the latest trial's now, drawn bold.
      state.trail = [];
      state.redraw = true;
      if (state.session) {
        const id = state.session.id;
        const epoch = state.session.epoch;
        // A demonstration's or an identification's path (no learned
        // profile of its own to draw) stays drawn as it was recorded.
        const shown = loadSession(id).then(() => {
          // A demonstration kept as the initial path began a new epoch.
          if (t.kind === "demonstration" && state.session?.id === id && state.session.epoch !== epoch) say(DEMONSTRATION_KEPT);
        });
        if (t.kind !== "learning" && t.samples > 0) shown.then(() => replayTrial(t.number, true)).catch(showError);
        else shown.catch(showError);
      }
      break;
    }
    case "accepted":
      // Any server of the fleet accepted a path of this session (this tab
      // said its own already).
      if (acceptedHere !== m.version) say(`path version ${m.version} accepted`);
      $("export-error").textContent = "";
      if (state.session) loadSession(state.session.id).catch(showError);
      break;
    case "changed":
      // The tuner started or ended: its section shows it (the session's
      // parameters change only by a change of their own).
      if (m.kind === "tuning") {
        loadTuning().then(renderControls).catch(showError);
        break;
      }
      // The session changed (this tab, another, another station): shown as it is now.
      if (state.session && (knownVersion(state.session.id) ?? 0) < m.event) {
        const id = state.session.id;
        const was = state.session.status;
        const wasName = state.session.name;
        loadSession(id)
          .then(() => {
            const now = state.session?.status;
            const renamed = state.session !== null && state.session.name !== wasName;
            // An archive (or its end) and a rename are said as what they
            // are; the session menu shows them too.
            if (now !== was || renamed) renderSessionList().catch(() => {});
            if (now !== was) say(now === "archived" ? "the session was archived elsewhere: it is kept as it is" : "the session was made active again elsewhere");
            else if (m.kind === "demonstration") say(DEMONSTRATION_KEPT);
            else return sayWhoChanged(id, m.event, m.kind, renamed ? wasName : undefined);
          })
          .catch(showError);
      }
      break;
    case "robot":
      // Any robot's trial started or ended, whatever session: the header
      // follows the session's robot.
      if (state.robot && m.robot_id === state.robot.id) {
        const name = [...$<HTMLSelectElement>("session-select").options].find((o) => o.value === String(m.session_id))?.dataset.name ?? `session ${m.session_id}`;
        state.robot = { ...state.robot, busy: m.running, running: m.running ? { session_id: m.session_id, session_name: name, trial: m.trial } : null };
        renderRobot();
        renderControls();
        settleStop();
        // Its trial ended: how (it may hold), as the robot's list says.
        if (!m.running) pollRobot().catch(() => {});
      }
      break;
    case "lagged":
      // Fell behind (a busy tab): the charts take the stored trial so far,
      // then the stream on from where it is.
      if (state.session && state.running === m.trial && !joining) {
        say(`the live view fell behind (${m.missed_samples ?? "some"} samples): catching up from the stored trial`);
        joinRunningTrial(state.session.id, m.trial).catch(showError);
      }
      break;
    case "error":
      // A push that outlasted its trial just ends.
      if (m.error.code !== "not_running") say(m.error.message, "error");
      break;
  }
}

/** Trial `n` as the status line names it: by its kind where it is not a learning trial. */
function trialName(n: number): string {
  const kind = (n === state.running ? runningKind : null) ?? state.trials.find((t) => t.number === n)?.kind;
  return kind === "identification" || kind === "demonstration" ? `${kind} ${n}` : `trial ${n}`;
}

/** How many samples of the running trial came so far, as its row says. */
function liveCount(): string {
  return `${chartSampleCount()} samples so far`;
}

/** What the page says once a demonstration became the initial path. */
const DEMONSTRATION_KEPT = "the demonstrated path is the session's initial path now: learning starts again from it";

/** The kind of the trial running now, as the live stream's start said. */
let runningKind: string | null = null;

/** Trial `n` of the session shown, started elsewhere: its row read and listed (this tab's own start lists it from its answer). */
function listStarted(n: number): void {
  const s = state.session;
  if (!s || state.trials.some((t) => t.number === n)) return;
  Promise.all([api.trial(s.id, n), api.accepted(s.id)])
    .then(([t, accepted]) => {
      if (state.session?.id !== s.id || state.trials.some((x) => x.number === t.number)) return;
      state.trials.push(t);
      renderTrials(accepted);
    })
    .catch(() => {});
}

/** A change of session `id` made elsewhere (event `event`), said as whose: the tuner's own (auto), a tuning applied, or another tab's, station's or script's. */
async function sayWhoChanged(id: number, event: number, kind: string, renamedFrom?: string): Promise<void> {
  const change = kind === "parameters" ? (await api.changes(id)).find((c) => c.id === event) : undefined;
  if (state.session?.id !== id) return;
  // A rename alone is no change of the parameters (the history has none).
  if (!change && renamedFrom !== undefined) return say(`renamed elsewhere: “${state.session.name}” (was “${renamedFrom}”)`);
  const by = changedBy(change?.what.by);
  say(change?.what.by?.tuner
    ? `${by} applied its recommendation: ${describeChange(change)} (Undo takes it back)`
    : by ? `${by} elsewhere: shown as it is now` : `the session changed elsewhere (${kind}): shown as it is now`);
}

/** The session's tuning mode. */
function tuningMode(): string {
  return state.session?.scenario.tuning ?? "advise";
}

/** A start asked and not answered yet: a second click (a double click, S pressed after it) starts nothing more. */
let starting = false;

async function start(kind: "learning" | "demonstration" | "identification"): Promise<void> {
  const s = state.session;
  // This page's trial runs already (its button not yet drawn disabled).
  if (!s || starting || state.running !== null) return;
  try {
    let body = {};
    if (kind === "identification") {
      // Said before the robot moves: what it will do, sized by the server to the limits.
      const m = await api.identification(s.id);
      // A robot with no world here: its environment is modelled from two trials.
      const withTrials = state.trials.filter((t) => t.status !== "running" && t.samples > 0).length;
      const later = state.robot && !state.robot.simulated && withTrials < 1 ? " once the next trial has run too (the robot is not simulated: its environment is modelled from two trials)" : "";
      const go = await ask("Identify the robot", `An identification trial: the robot goes along the path at the next trial's pace, from where that trial starts. Meanwhile ${m.description}. Nothing is learned; ${tuningMode() === "off" ? "tuning is off: Tune from the latest trial then identifies the robot from it" : `the tuner identifies the robot's delay, lag and sensor from it and recommends parameters${later}`}. The session's limits stay in force.`, [
        { label: "Identify", value: true, primary: true },
      ]);
      if (!go) return; // cancelled: nothing starts
      body = { kind };
    }
    if (kind === "demonstration") {
      const keep = await ask("Demonstrate", "Guide the robot along the path by hand. Use the demonstrated path as the session's initial path afterwards?", [
        { label: "Demonstrate only", value: false },
        { label: "Demonstrate and use it", value: true, primary: true },
      ]);
      if (keep === null) return; // cancelled: nothing starts
      body = { kind, use_as_initial_path: keep };
    }
    if (starting || state.running !== null) return; // another start was answered while a dialog asked
    starting = true;
    const t = await api.startTrial(s.id, body).finally(() => (starting = false));
    state.running = t.number;
    // Known before the list is read again: the status line names its kind.
    if (!state.trials.some((x) => x.number === t.number)) state.trials.push(t);
    // Start is no longer offered from now, not once the list is read again.
    renderControls();
    renderTrials(await api.accepted(s.id));
  } catch (e) {
    showError(e);
    // A refused start says why in full, where it stays until read (the
    // header's line is cut short: an arm's reach, its link).
    if (e instanceof ApiError) alarm(`No trial started: ${errorText(e)}`);
  }
}

/** Stops the robot: the trial it runs, whatever session it is of (the page may show another). */
async function stop(): Promise<void> {
  if (!state.session) return stopEvery();
  const r = state.robot;
  if (!r || !robotBusy()) return;
  try {
    const out = await api.stopRobot(r.id);
    const own = out.session_id === state.session?.id;
    const n = out.trial.number;
    // This session's trial whose end arrived on the live stream meanwhile:
    // its message stays.
    if (own && state.running !== n) return;
    const other = own ? "" : ` (trial ${n} of another session)`;
    const by = r.driven_here ? "" : ` (asked of ${r.driven_by?.split(" (")[0] ?? "the server driving it"})`;
    say(`stopping${other}${by}: the robot holds`);
    stopping = { session: out.session_id, trial: n, what: own ? `trial ${n}` : `trial ${n} of another session` };
    followStop();
  } catch (e) {
    showError(e);
    // Perhaps it ended meanwhile: ask again what the robot does.
    pollRobot().catch(() => {});
  }
}

/** Where no session is shown: stops every robot that runs a trial, each said as it is asked. */
async function stopEvery(): Promise<void> {
  const busy = robots.filter((r) => r.running);
  const asked = await Promise.allSettled(busy.map((r) => api.stopRobot(r.id)));
  const words = asked.map((a, i) =>
    a.status === "fulfilled" ? `trial ${a.value.trial.number} of “${busy[i].running?.session_name ?? "?"}” on ${busy[i].name}` : null,
  );
  const failed = asked.find((a): a is PromiseRejectedResult => a.status === "rejected");
  if (words.some((w) => w !== null)) say(`stopping ${words.filter((w) => w !== null).join(", ")}: the robot holds`);
  if (failed) showError(failed.reason);
  pollRobot().catch(() => {});
}

/** Downloads the latest accepted path in the export form's format; a refusal shown beside the form, unreachable points on the workspace. */
async function exportAccepted(f: HTMLFormElement): Promise<void> {
  const s = state.session;
  if (!s) return;
  const v = (n: string) => (f.elements.namedItem(n) as HTMLInputElement).value;
  const out = $("export-error");
  out.textContent = "";
  state.unreachable = null;
  state.redraw = true;
  const accepted = await api.accepted(s.id);
  const last = accepted[accepted.length - 1];
  if (!last) {
    out.textContent = "Accept a path first: the export takes the latest accepted path.";
    return;
  }
  const res = await fetch(`/api/v1/accepted-paths/${last.id}/export?${exportQuery(v)}`);
  if (!res.ok) {
    const err = await toApiError(res);
    const read = unreachable(err.message);
    const far = read && { ...read, points: err.pointsS ?? undefined };
    state.unreachable = far;
    state.redraw = true;
    const why = err.message.match(/\(([^()]*)\)\s*$/)?.[1] ?? err.message.split(": ").pop();
    out.textContent = far
      ? `The target cannot reach ${far.count} point(s) of the path, the first at s = ${far.firstS.toFixed(3)} m (${why}; ringed on the workspace): move the target frame closer or pick another arm.`
      : plainMessage(err.message, err.field);
    out.title = err.message;
    say("export refused: the reason is beside the export form", "error");
    return;
  }
  const blob = await res.blob();
  const link = document.createElement("a");
  link.href = URL.createObjectURL(blob);
  link.download = exportFileName(s.id, last.version, v("format"), v("arm"));
  link.click();
  URL.revokeObjectURL(link.href);
  const timing = describeJointTiming(res.headers.get("x-silc-joint-timing"));
  say(`exported accepted path v${last.version} as ${v("format")} (${link.download})${timing ? `; ${timing}` : ""}`);
}

/** The arms the server has URDFs for, offered for the joint trajectory. */
export async function loadArms(): Promise<void> {
  const form = $<HTMLFormElement>("export-form");
  const sel = form.elements.namedItem("arm") as HTMLSelectElement;
  const end = form.elements.namedItem("end") as HTMLInputElement;
  const arms = (await api.urdfs()).filter((u) => !u.error);
  for (const u of arms) {
    const o = document.createElement("option");
    o.value = u.name;
    o.textContent = `${u.name} (${u.joints.length} joints)`;
    sel.append(o);
  }
  // The chosen arm's links to end at, its tool frame by default; the
  // fields the format uses (the others shown off) and what it takes.
  const format = form.elements.namedItem("format") as HTMLSelectElement;
  const orientation = form.elements.namedItem("orientation") as HTMLSelectElement;
  const offer = () => {
    const u = arms.find((a) => a.name === sel.value);
    $("arm-links").replaceChildren(...(u?.links ?? []).map((l) => Object.assign(document.createElement("option"), { value: l })));
    end.placeholder = u?.end_joint ? `tool frame (${u.end_joint})` : "the tool frame";
    const uses = EXPORT_FIELDS[format.value] ?? [];
    for (const name of ["arm", "end", "orientation", "tilt"]) {
      const el = form.elements.namedItem(name) as HTMLInputElement | HTMLSelectElement;
      el.disabled = !uses.includes(name) || (name !== "arm" && !u) || (name === "tilt" && orientation.value !== "normal");
    }
    $("export-uses").textContent = `${exportUses(format.value, u?.name ?? "")}.`;
  };
  // A chosen arm with a comfortable place: the accepted path centred there.
  const place = () => {
    const c = arms.find((a) => a.name === sel.value)?.comfortable_center_m;
    const p = path();
    if (!c || !p) return;
    const pts = state.accepted ? profilePoints(p, state.accepted[0].grid.cell, state.accepted[0].values) : p.points;
    const xs = pts.map((q) => q[0]);
    const ys = pts.map((q) => q[1]);
    const mid = [(Math.min(...xs) + Math.max(...xs)) / 2, (Math.min(...ys) + Math.max(...ys)) / 2];
    const set = (n: string, v: number) => ((form.elements.namedItem(n) as HTMLInputElement).value = String(Math.round(v * 1000) / 1000));
    set("x_m", c[0] - mid[0]);
    set("y_m", c[1] - mid[1]);
    set("z_m", c[2]);
    for (const n of ["roll_rad", "pitch_rad", "yaw_rad"]) set(n, 0);
    say(`the path placed where ${sel.value} reaches it comfortably: centred at (${c.join(", ")}) m in its base frame (target frame)`);
  };
  // The chosen arm's reach of the accepted path where the frame puts it,
  // asked again a moment after each edit.
  let asked = 0;
  let timer: number | undefined;
  const showReach = async () => {
    const out = $("export-reach");
    const s = state.session;
    if (!s || sel.value === "" || !(EXPORT_FIELDS[format.value] ?? []).includes("arm")) {
      out.textContent = "";
      return;
    }
    const mine = ++asked;
    const accepted = await api.accepted(s.id);
    const last = accepted[accepted.length - 1];
    if (mine !== asked) return;
    if (!last) {
      out.textContent = "reach: accept a path first";
      return;
    }
    const v = (n: string) => (form.elements.namedItem(n) as HTMLInputElement).value;
    try {
      const r = await api.reach(sel.value, reachQuery(v, last.id));
      if (mine !== asked) return;
      out.textContent = describeReach(r);
      out.title = r.why ?? "";
      out.dataset.share = String(r.share);
    } catch (e) {
      if (mine === asked) out.textContent = `reach: ${errorText(e)}`;
    }
  };
  const reachSoon = () => {
    if (timer !== undefined) clearTimeout(timer);
    timer = window.setTimeout(() => showReach().catch(() => {}), 300);
  };
  sel.addEventListener("change", () => {
    offer();
    place();
    reachSoon();
  });
  for (const control of [format, orientation]) {
    control.addEventListener("change", () => {
      offer();
      reachSoon();
    });
  }
  for (const n of ["x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad", "end", "orientation", "tilt"]) {
    (form.elements.namedItem(n) as HTMLElement).addEventListener("input", reachSoon);
    (form.elements.namedItem(n) as HTMLElement).addEventListener("change", reachSoon);
  }
  offer();
}

/** The version this tab accepted last: the live stream's word of it is not said again. */
let acceptedHere: number | null = null;

/** Wires the trial controls, accept, reset, export and the session list. */
export function initSessions(): void {
  whenStale((id) => {
    if (state.session?.id === id) {
      loadSession(id)
        .then(() => say("the session changed elsewhere meanwhile: nothing was applied; it is shown as it is now — edit again", "error"))
        .catch(showError);
    }
  });
  $("start").addEventListener("click", () => start("learning"));
  $("demo").addEventListener("click", () => start("demonstration"));
  $("identify").addEventListener("click", () => start("identification"));
  $("stop").addEventListener("click", stop);
  $("undo").addEventListener("click", undoChange);
  document.addEventListener("keydown", (e) => {
    if (e.key === "Escape" && permitted($("stop"))) stop();
  });
  $("alert-close").addEventListener("click", () => ($("alert").hidden = true));
  $("suggest-close").addEventListener("click", () => ($("suggest").hidden = true));
  $("suggest-accept").addEventListener("click", () => $("accept").click());
  setInterval(() => pollRobot().catch(() => {}), 2000);
  // At once too: a page opened while a robot runs (the library's, the
  // audit's) can stop it from its first second.
  pollRobot().catch(() => {});

  const acceptDialog = $<HTMLDialogElement>("accept-dialog");
  const acceptForm = $<HTMLFormElement>("accept-form");
  $("accept").addEventListener("click", () => {
    const s = state.session;
    if (!s) return;
    (acceptForm.querySelector(".error") as HTMLElement).textContent = "";
    // What is kept: the path the latest completed learning trial since the
    // reset learned (the server's rule), with how well it did.
    const from = [...state.trials].reverse().find((t) => t.epoch === s.epoch && t.kind === "learning" && t.status === "completed" && !t.discarded_at);
    const said = $("accept-from");
    const ef = from?.mean_abs_force_error_n;
    const above = ef != null && ef > s.accept_threshold_n;
    said.textContent = from
      ? `The path trial ${from.number} learned${ef == null ? "" : `: its mean |force error| ${ef.toPrecision(3)} N, ${above ? "above" : "within"} the accept threshold ${s.accept_threshold_n} N`}.${above ? " It is kept as it is; to keep an earlier one, discard the later trials first." : ""}`
      : "";
    said.className = above ? "hint warn" : "hint";
    acceptDialog.showModal();
  });
  $("accept-cancel").addEventListener("click", () => acceptDialog.close());
  acceptForm.addEventListener("submit", async (e) => {
    e.preventDefault();
    const s = state.session;
    if (!s) return;
    const field = (n: string) => (acceptForm.elements.namedItem(n) as HTMLInputElement).value.trim();
    try {
      const a = await api.accept(s.id, { name: field("name") || undefined, comment: field("comment") || undefined });
      acceptDialog.close();
      // "Accept a path first" is answered now.
      $("export-error").textContent = "";
      acceptedHere = a.version;
      say(`accepted as version ${a.version}${a.name ? ` (${a.name})` : ""}`);
      await loadSession(s.id);
    } catch (err) {
      (acceptForm.querySelector(".error") as HTMLElement).textContent = err instanceof ApiError ? err.message : String(err);
    }
  });

  /** The shown session archived or made active again, said so; the list too. */
  const setStatus = async (status: "active" | "archived", said: string): Promise<void> => {
    const s = state.session;
    if (!s) return;
    try {
      await api.patchSession(s.id, { status });
      await loadSession(s.id);
      renderSessionList().catch(() => {});
      say(said);
    } catch (e) {
      showError(e);
    }
  };
  $("unarchive").addEventListener("click", () => setStatus("active", "the session is active again"));
  $("archive").addEventListener("click", async () => {
    const s = state.session;
    if (!s) return;
    const sure = await ask("Archive", `Keep “${s.name}” as it is? Its trials, obstacles and accepted paths stay; no trial runs and nothing changes until it is made active again.`, [
      { label: "Archive", value: true, primary: true },
    ]);
    if (sure) await setStatus("archived", "the session is archived: kept as it is (Make active again to change it)");
  });

  $("reset").addEventListener("click", async () => {
    const s = state.session;
    if (!s) return;
    const sure = await ask("Reset", "Start learning again from the initial path? The trials so far stay in the history.", [
      { label: "Reset", value: true, primary: true },
    ]);
    if (!sure) return;
    try {
      await api.reset(s.id);
      state.profiles.clear();
      await loadSession(s.id);
      say("reset: learning starts again from the initial path");
    } catch (e) {
      showError(e);
    }
  });

  $("export-form").addEventListener("submit", (e) => {
    e.preventDefault();
    exportAccepted(e.target as HTMLFormElement).catch((err) => ($("export-error").textContent = errorText(err)));
  });
  $<HTMLSelectElement>("session-select").addEventListener("change", (e) => showSession(Number((e.target as HTMLSelectElement).value)).catch(showError));
  // The robot busy in another session: a link there.
  $<HTMLAnchorElement>("robot-busy").addEventListener("click", (e) => {
    e.preventDefault();
    const id = state.robot?.running?.session_id;
    if (id !== undefined) showSession(id).catch(showError);
  });
  // Back and Forward go through the sessions shown.
  window.addEventListener("popstate", () => {
    const id = Number(new URLSearchParams(location.search).get("session"));
    // Against the session asked for last: it may still be loading.
    if (id && id !== (wanted ?? state.session?.id)) {
      $<HTMLSelectElement>("session-select").value = String(id);
      loadSession(id, true).catch(showError);
    }
  });
}

/** Shows session `id` as a new history entry: Back returns to the one shown before. */
export async function showSession(id: number): Promise<void> {
  if (id === (wanted ?? state.session?.id)) return;
  const url = new URL(location.href);
  url.searchParams.set("session", String(id));
  history.pushState(null, "", url);
  $<HTMLSelectElement>("session-select").value = String(id);
  await loadSession(id, true);
}
