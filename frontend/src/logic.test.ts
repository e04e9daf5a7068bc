import { describe, expect, it } from "vitest";
import { View, Polyline, profilePoints, hit, shapeFromDrag, evaluate, niceStep, pushForce, clampPx } from "./geometry";
import { Series, envelope, interpolate } from "./buffer";
import { describeFields, describeReach, reachQuery, exportUses, proposeName, inputFor, presetInputs, newSessionBody, exportQuery, EXPORT_EXTENSION, plainMessage, checkInputs, paramInputs, paramsPatch, exportFileName, unreachable, describeJointTiming } from "./requests";
import { PARAMS_FORM, SESSION_FORM } from "./forms.test-support";
import { barHeights, formatForce, useLog } from "./bars";
import { backoff } from "./live";
import { request, ApiError } from "./api";
import { cellColour, axisPosition, cellAt, describeCell, edgeNote, layout, runs, type SweepReport } from "./heatmap";
import { allows } from "./roles";
import { currentView, describeEvent } from "./library";

describe("view", () => {
  it("round-trips world and canvas points and fits a box", () => {
    const v = new View();
    v.fit([0.5, -0.1], [0.9, 0.1], 800, 400, 40);
    const [px, py] = v.toPx([0.7, 0]);
    expect(px).toBeCloseTo(400);
    expect(py).toBeCloseTo(200);
    const w = v.toWorld(v.toPx([0.61, 0.02]));
    expect(w[0]).toBeCloseTo(0.61);
    expect(w[1]).toBeCloseTo(0.02);
  });
  it("zooms about the pointer", () => {
    const v = new View(100, 0, 0);
    const before = v.toWorld([50, 50]);
    v.zoomAt([50, 50], 2);
    const after = v.toWorld([50, 50]);
    expect(after[0]).toBeCloseTo(before[0]);
    expect(after[1]).toBeCloseTo(before[1]);
  });
});

describe("path", () => {
  it("offsets along the left normal", () => {
    const p = new Polyline([[0.5, 0], [0.9, 0]]);
    expect(p.length).toBeCloseTo(0.4);
    const [x, y] = p.at(0.2, 0.05);
    expect(x).toBeCloseTo(0.7);
    expect(y).toBeCloseTo(0.05);
    const pts = profilePoints(p, 0.1, [0, 0.1, 0, 0, 0]);
    expect(pts[1][1]).toBeCloseTo(0.1);
    expect(pts[4][0]).toBeCloseTo(0.9);
  });
  it("hit-tests and draws shapes from a drag", () => {
    const r = shapeFromDrag("rectangle", [0.6, 0.1], [0.7, -0.1]);
    expect(r.center_m[0]).toBeCloseTo(0.65);
    expect(hit(r, [0.65, 0])).toBe(true);
    expect(hit(r, [0.75, 0])).toBe(false);
    const c = shapeFromDrag("circle", [0, 0], [0.03, 0.04]);
    expect(c.radius_m).toBeCloseTo(0.05);
    expect(hit(c, [0.049, 0])).toBe(true);
  });
});

describe("grid and push", () => {
  it("steps the grid by 1, 2 or 5 × 10^k", () => {
    expect(niceStep(0.03)).toBeCloseTo(0.05);
    expect(niceStep(0.11)).toBeCloseTo(0.2);
    expect(niceStep(1)).toBeCloseTo(1);
    expect(niceStep(7)).toBeCloseTo(10);
  });
  it("pushes 100 N per metre of drag, clamped to the limit", () => {
    // Dragging 5 cm towards positive offsets pulls the robot that way: −5 N measured.
    expect(pushForce(0.05, 40)).toBeCloseTo(-5);
    expect(pushForce(-1, 40)).toBe(40);
    expect(pushForce(1, 10)).toBe(-10);
  });
});

describe("desired force", () => {
  it("evaluates every kind the server sends", () => {
    expect(evaluate({ kind: "constant", value: 1 }, 3)).toBe(1);
    expect(evaluate({ kind: "linear", intercept: 1, slope: -0.5 }, 2)).toBe(0);
    expect(evaluate({ kind: "table", points: [[0, 0], [1, 2]] }, 0.25)).toBeCloseTo(0.5);
    expect(evaluate({ kind: "table", points: [[0, 0], [1, 2]] }, 5)).toBe(2);
    expect(evaluate({ kind: "sines", terms: [{ amplitude: 2, wavenumber: 1 }] }, Math.PI / 2)).toBeCloseTo(2);
    expect(evaluate(undefined, 1)).toBe(0);
  });
});

describe("series", () => {
  it("keeps the latest points in order", () => {
    const s = new Series(3);
    for (let i = 0; i < 5; i++) s.push(i, i * 10);
    expect(s.arrays()).toEqual([[2, 3, 4], [20, 30, 40]]);
  });
});

describe("interpolate", () => {
  it("interpolates inside and holds at the ends", () => {
    expect(interpolate([], [], 1)).toBeNull();
    expect(interpolate([0, 1, 3], [0, 10, 30], 2)).toBeCloseTo(20);
    expect(interpolate([0, 1, 3], [0, 10, 30], -1)).toBe(0);
    expect(interpolate([0, 1, 3], [0, 10, 30], 9)).toBe(30);
  });
});

describe("envelope", () => {
  it("keeps peaks while thinning long series", () => {
    const xs = Array.from({ length: 10000 }, (_, i) => i);
    const ys = xs.map((i) => (i === 4321 ? 100 : Math.sin(i / 100)));
    const [ex, ey] = envelope(xs, [ys], 100);
    expect(ex.length).toBeLessThan(400);
    expect(Math.max(...ey)).toBe(100);
    expect(ex).toEqual([...ex].sort((a, b) => a - b));
  });
  it("leaves short series alone", () => {
    expect(envelope([1, 2], [[3, 4]], 100)).toEqual([[1, 2], [3, 4]]);
  });
});

describe("bars and reconnects", () => {
  it("scale to the largest bar or the threshold", () => {
    const { heights } = barHeights([{ label: "1", value: 2 }, { label: "2", value: 1 }], 0.5, 100);
    expect(heights).toEqual([100, 50]);
  });
  it("back off up to 5 s", () => {
    expect(backoff(0)).toBe(250);
    expect(backoff(10)).toBe(5000);
  });
});

describe("api errors", () => {
  it("carry the server's code, message and field", async () => {
    const fake = (async () =>
      new Response(JSON.stringify({ error: { code: "invalid", message: "must be > 0", field: "scenario.learning_rate_m_n" } }), { status: 422 })) as typeof fetch;
    const err = (await request("POST", "/sessions", {}, fake).catch((e: unknown) => e)) as ApiError;
    expect(err).toBeInstanceOf(ApiError);
    expect(err.status).toBe(422);
    expect(err.field).toBe("scenario.learning_rate_m_n");
  });
});

describe("heat map", () => {
  const cell = (median: number | null, osc = 0, unst = 0) => ({ median_trials: median, converged_fraction: median ? 1 : 0, oscillating_fraction: osc, unstable_fraction: unst, peak_force_n: 1 });
  it("colours by trials to converge and flags oscillation and instability", () => {
    expect(cellColour(cell(1), 10)).toBe("rgb(26,150,65)");
    expect(cellColour(cell(10), 10)).toBe("rgb(254,224,80)");
    expect(cellColour(cell(null), 10)).toBe("rgb(170,170,170)");
    expect(cellColour(cell(2, 0.6), 10)).toBe("rgb(240,140,30)");
    expect(cellColour(cell(2, 0.6, 0.5), 10)).toBe("rgb(200,40,40)");
  });
  it("places values on log and linear axes and finds the cell under the pointer", () => {
    expect(axisPosition([0.1, 1, 10], 1, true)).toBeCloseTo(1.5);
    expect(axisPosition([-0.02, 0, 0.02], 0.01, false)).toBeCloseTo(2);
    const r = { learning_rates_m_n: [0.1, 1, 10], speed_changes_m_s: [-0.01, 0.01], trials: 5, cells: [cell(1), cell(2), cell(null), cell(3), cell(4), cell(5, 0, 1)] } as unknown as SweepReport;
    const l = layout(400, 200, 1);
    // Bottom-left is the lowest speed change at the smallest λ.
    expect(cellAt(r, l, l.left + 1, l.top + l.height - 1)).toEqual({ col: 0, row: 0 });
    expect(cellAt(r, l, l.left + l.width - 1, l.top + 1)).toEqual({ col: 2, row: 1 });
    expect(cellAt(r, l, 0, 0)).toBeNull();
    expect(describeCell(r, 2, 1)).toContain("unstable 100 %");
    expect(describeCell(r, 0, 0)).toContain("median 1 trial(s)");
  });
});

describe("estimate marks", () => {
  it("finds the runs of marked cells", () => {
    expect(runs([true, false, false, true, false], false)).toEqual([[1, 3], [4, 5]]);
    expect(runs([true, true], false)).toEqual([]);
    expect(runs([false], false)).toEqual([[0, 1]]);
  });
});

describe("forms", () => {
  const teach = {
    name: "teach-one-obstacle", description: "around one obstacle",
    scenario: { path: { points: [[0.5, 0], [0.9, 0]] }, learning_rate_m_n: 0.08, impedance: { mass_kg: 1, damping_n_s_m: 6, stiffness_n_m: 9 }, desired_force_n: [{ kind: "constant", value: 0 }] },
  };
  it("map the server's fields onto the form's inputs", () => {
    expect(inputFor("scenario.learning_rate_m_n", SESSION_FORM)).toBe("learning_rate_m_n");
    // A point of the path: its first input; the path as a whole: the start.
    expect(inputFor("scenario.path.points[1]", SESSION_FORM)).toBe("x1");
    expect(inputFor("scenario.path", SESSION_FORM)).toBe("x0");
    expect(inputFor("scenario.desired_force_n[0].value", SESSION_FORM)).toBe("desired_force_n");
    expect(inputFor("scenario.desired_force_n", SESSION_FORM)).toBe("desired_force_n");
    expect(inputFor("scenario.impedance", SESSION_FORM)).toBe("mass_kg");
    expect(inputFor("safety.force_n.value", SESSION_FORM)).toBe("force_limit_n");
    expect(inputFor("nothing.here", SESSION_FORM)).toBeNull();
    expect(inputFor("scenario.environment.stiffness_n_m", SESSION_FORM)).toBeNull();
  });
  it("fill in a preset's scenario", () => {
    expect(presetInputs(teach as never, SESSION_FORM)).toEqual({
      x0: "0.5", y0: "0", x1: "0.9", y1: "0", learning_rate_m_n: "0.08", mass_kg: "1", damping_n_s_m: "6", stiffness_n_m: "9", desired_force_n: "0",
    });
    const ramp = { ...teach, scenario: { path: { points: [[0, 0], [1, 0], [2, 1]] }, desired_force_n: [{ kind: "linear", intercept: 1, slope: -0.1 }] } };
    expect(presetInputs(ramp as never, SESSION_FORM)).toEqual({ x0: "", y0: "", x1: "", y1: "", desired_force_n: "" });
  });
  it("send only what the operator changed, and no limits unless typed", () => {
    const filled: Record<string, string> = {
      x0: "0.5", y0: "0", x1: "0.9", y1: "0", learning_rate_m_n: "0.35", mass_kg: "10", damping_n_s_m: "16", stiffness_n_m: "19",
      desired_force_n: "1", q_filter_m: "off", max_change_m: "off", deadband_n: "off", soft_start_m: "off",
    };
    const values: Record<string, string> = { ...filled, name: "UI teaching", robot_id: "1", preset: "surface-fd1", force_limit_n: "", accept_threshold_n: "0.05" };
    // Untouched: the preset's experiment, the robot's limits.
    const body = newSessionBody((n) => values[n] ?? "", SESSION_FORM, filled);
    expect(body.robot_id).toBe(1);
    expect(body.preset).toBe("surface-fd1");
    expect(body.overrides).toBeUndefined();
    expect(body.safety).toBeUndefined();
    // Changed: only those fields; a typed force limit alone.
    const edited = newSessionBody((n) => ({ ...values, learning_rate_m_n: "0.2", x1: "1.0", q_filter_m: "0.2", deadband_n: "off", force_limit_n: "30" })[n] ?? "", SESSION_FORM, filled);
    expect(edited.overrides).toEqual({ learning_rate_m_n: 0.2, path: { points: [[0.5, 0], [1.0, 0]] }, robustness: { q_filter_m: 0.2 } });
    expect(edited.safety).toEqual({ force_n: { value: 30 } });
    const on = newSessionBody((n) => ({ ...values, soft_start_m: "0.02", max_change_m: "0.04" })[n] ?? "", SESSION_FORM, { ...filled });
    expect(on.overrides?.robustness).toEqual({ max_change_per_trial_m: 0.04, soft_start_m: 0.02 });
  });
  it("map a refused robustness field to its input", () => {
    expect(inputFor("scenario.robustness.force_deadband_n", SESSION_FORM)).toBe("deadband_n");
  });
  it("ask for an export with only the limits given", () => {
    const values: Record<string, string> = { format: "ros2-joint-trajectory", v: "0.25", a: "1", dt: "0.008", j: "", arm: "six-joint-demo", x_m: "-0.2", y_m: "" };
    const q = exportQuery((n) => values[n] ?? "");
    expect(q.get("urdf_name")).toBe("six-joint-demo");
    expect(q.get("x_m")).toBe("-0.2");
    expect(q.has("max_jerk_m_s3")).toBe(false);
    expect(q.has("y_m")).toBe(false);
    expect(EXPORT_EXTENSION[values.format]).toBe("yaml");
    expect(exportQuery((n) => ({ ...values, format: "csv" })[n] ?? "").has("urdf_name")).toBe(false);
    // The end link and the tool's orientation go with an arm from a URDF.
    const arm = exportQuery((n) => ({ ...values, end: " tool0 ", orientation: "normal" })[n] ?? "");
    expect([arm.get("end_joint"), arm.get("orientation")]).toEqual(["tool0", "normal"]);
    expect(exportQuery((n) => ({ ...values, orientation: "normal", tilt: "10" })[n] ?? "").get("tilt_tolerance_deg")).toBe("10");
    expect(exportQuery((n) => ({ ...values, orientation: "fixed", tilt: "10" })[n] ?? "").has("tilt_tolerance_deg")).toBe(false);
    expect(exportQuery((n) => ({ ...values, arm: "", end: "tool0", orientation: "normal" })[n] ?? "").has("orientation")).toBe(false);
    // URScript is solved with the arm chosen, as the joint export is.
    expect(exportQuery((n) => ({ ...values, format: "urscript", arm: "ur5" })[n] ?? "").get("urdf_name")).toBe("ur5");
    expect(exportQuery((n) => ({ ...values, format: "urscript", arm: "" })[n] ?? "").has("urdf_name")).toBe(false);
    expect(exportUses("csv", "ur5")).not.toMatch(/arm/);
    expect(exportUses("urscript", "ur5")).toMatch(/the arm ur5/);
  });
});

describe("plain errors and checks", () => {
  it("say a server's refusal in the operator's words", () => {
    expect(plainMessage("learning_rate_m_n = -1 is out of range: must be > 0", "overrides.learning_rate_m_n")).toBe("λ (m/N) must be greater than 0 (it was -1)");
    expect(plainMessage("invalid type: null, expected f64 at line 1 column 85", "scenario.impedance.mass_kg")).toBe("m (kg) needs a number");
    expect(plainMessage("something else at line 1 column 3", null)).toBe("something else");
  });
  it("find every wrong field at once", () => {
    const wrong: Record<string, string> = { learning_rate_m_n: "", mass_kg: "-1", damping_n_s_m: "0", q_filter_m: "abc", deadband_n: "off", y0: "x" };
    const v = (n: string) => wrong[n] ?? "0.1";
    // The document's rules: c > 0 as the server checks it, a point a number.
    expect(checkInputs(v, SESSION_FORM)).toEqual({
      learning_rate_m_n: "λ (m/N) needs a number", mass_kg: "m (kg) must be greater than 0", damping_n_s_m: "c (N·s/m) must be greater than 0",
      q_filter_m: "Q-filter (m) needs a number, or off", y0: "start y needs a number",
    });
    // Empty where the form may leave it so (the preset's own kept).
    expect(checkInputs((n) => (n === "learning_rate_m_n" ? "" : "0.1"), SESSION_FORM, (n) => n === "learning_rate_m_n")).toEqual({});
  });
  it("send only the parameters changed, each at its field", () => {
    const session = { scenario: { path: { points: [] }, learning_rate_m_n: 0.08, impedance: { mass_kg: 1, damping_n_s_m: 6, stiffness_n_m: 9 },
      desired_force_n: [{ kind: "constant" as const, value: 0 }], robustness: { q_filter_m: 0.3, max_change_per_trial_m: 0.04, force_deadband_n: 0.02, soft_start_m: 0.02, force_tare_s: null } }, accept_threshold_n: 0.05 };
    const was = paramInputs(session, PARAMS_FORM);
    expect(was.tare_s).toBe("off");
    expect(paramsPatch((n) => was[n], was, PARAMS_FORM)).toBeNull();
    const now: Record<string, string> = { ...was, learning_rate_m_n: "0.1", deadband_n: "off" };
    expect(paramsPatch((n) => now[n], was, PARAMS_FORM)).toEqual({ overrides: { learning_rate_m_n: 0.1, robustness: { force_deadband_n: null } } });
    // The impedance's one field changed; a constant force with its kind, as the document's alternatives say.
    const more: Record<string, string> = { ...was, damping_n_s_m: "7", desired_force_n: "0.5" };
    expect(paramsPatch((n) => more[n], was, PARAMS_FORM)).toEqual({ overrides: { impedance: { damping_n_s_m: 7 }, desired_force_n: [{ kind: "constant", value: 0.5 }] } });
    const threshold: Record<string, string> = { ...was, accept_threshold_n: "0.1" };
    expect(paramsPatch((n) => threshold[n], was, PARAMS_FORM)).toEqual({ accept_threshold_n: 0.1 });
    expect(inputFor("overrides.impedance.mass_kg", PARAMS_FORM)).toBe("mass_kg");
    expect(inputFor("overrides.robustness.force_tare_s", PARAMS_FORM)).toBe("tare_s");
  });
});

describe("export names and refusals", () => {
  it("name the two ROS 2 files apart", () => {
    expect(exportFileName(1, 1, "ros2-path")).toBe("silc-session1-v1-path.yaml");
    expect(exportFileName(1, 1, "ros2-joint-trajectory")).toBe("silc-session1-v1-joints.yaml");
    expect(exportFileName(2, 3, "json")).toBe("silc-session2-v3.json");
    expect(exportFileName(1, 1, "ros2-joint-trajectory", "ur5")).toBe("silc-session1-v1-joints-ur5.yaml");
    expect(exportFileName(1, 1, "ros2-joint-trajectory", "panda")).toBe("silc-session1-v1-joints-panda.yaml");
    expect(exportFileName(1, 1, "urscript", "../x y")).toBe("silc-session1-v1-urscript-x-y.script");
    expect(exportFileName(1, 1, "csv", "ur5")).toBe("silc-session1-v1.csv");
  });
  it("read the unreachable points from the message", () => {
    expect(unreachable("frame: 252 point(s) the URDF arm cannot reach within its joint limits, the first at s = 0.0100 m (beyond the arm's reach)")).toEqual({ count: 252, firstS: 0.01 });
    expect(unreachable("200 point(s) outside the target's workspace, the first at s = 0.2010 m")).toEqual({ count: 200, firstS: 0.201 });
    expect(unreachable("max_velocity_m_s must be > 0")).toBeNull();
    // The closed form's refusal says what became of each branch after it.
    expect(unreachable("frame: 76 point(s) the URDF arm cannot reach within its joint limits on any branch, the first at s = 0.3001 m (shoulder left, wrist up, elbow up: out of reach at s = 0.3001 m; …)")).toEqual({ count: 76, firstS: 0.3001 });
  });
  it("say how a joint export holds the joints' limits", () => {
    const header = JSON.stringify({
      retimed: true, limiting_joint: "wrist_3_joint", limit: "acceleration", at_s_m: 0.1234, peak_velocity_share: 0.61, peak_acceleration_share: 0.963,
      least_speed_share: 0.17, slowest_at_s_m: 0.25, duration_s: 3.18, sample_period_s: 0.008, acceleration_source: "ur_moveit_config",
    });
    expect(describeJointTiming(header)).toBe("re-timed for the joints' limits: wrist_3_joint at 96 % of its acceleration limit at s = 0.123 m, slowed to 17 % of the planned speed at s = 0.250 m; 3.18 s");
    const kept = JSON.stringify({ retimed: false, limiting_joint: "elbow_joint", limit: "velocity", at_s_m: 0.4, peak_velocity_share: 0.2, peak_acceleration_share: 0.1, least_speed_share: null, slowest_at_s_m: null, duration_s: 2.09, sample_period_s: 0.008, acceleration_source: "x" });
    expect(describeJointTiming(kept)).toBe("the joints within their limits as planned: elbow_joint at 20 % of its velocity limit at s = 0.400 m; 2.09 s");
    const leaned = JSON.stringify({ ...JSON.parse(kept), tilt: { tolerance_deg: 10, max_deg: 2.5, at_s_m: 0.38, tilted_samples: 113, samples: 341 } });
    expect(describeJointTiming(leaned)).toBe("the joints within their limits as planned: elbow_joint at 20 % of its velocity limit at s = 0.400 m; the tool leaning from the normal at 113 of 341 points, up to 2.5° at s = 0.380 m; 2.09 s");
    expect(describeJointTiming(null)).toBe("");
    expect(describeJointTiming("not json")).toBe("");
  });
});

describe("bar values and the lab's grid", () => {
  it("write small forces apart and pick a log scale across decades", () => {
    expect(formatForce(0.0002)).toBe("0.0002");
    expect(formatForce(0.003)).toBe("0.003");
    expect(formatForce(0.8675)).toBe("0.87");
    expect(useLog([{ label: "1", value: 0.9 }, { label: "2", value: 0.003 }], 0.05)).toBe(true);
    expect(useLog([{ label: "1", value: 0.09 }, { label: "2", value: 0.03 }], 0.05)).toBe(false);
    const { heights } = barHeights([{ label: "1", value: 0.9 }, { label: "2", value: 0.003 }], 0.05, 100, true);
    expect(heights[1]).toBeGreaterThan(5);
  });
  it("say when the recommended λ is at the grid's edge", () => {
    expect(edgeNote([0.008, 0.08, 8], 8)).toMatch(/upper edge/);
    expect(edgeNote([0.008, 0.08, 8], 0.008)).toMatch(/lower edge/);
    expect(edgeNote([0.008, 0.08, 8], 0.08)).toBe("");
  });
});

describe("spikes", () => {
  it("are clipped near the canvas, keeping their direction", () => {
    expect(clampPx([100, 50], 800, 400)).toEqual([100, 50]);
    expect(clampPx([100, -1e9], 800, 400)).toEqual([100, -3200]);
    expect(clampPx([1e12, 1e12], 800, 400)).toEqual([3200, 3200]);
  });
});

describe("robot link", () => {
  it("shows the link its kind describes, and one another server drives", async () => {
    const { linkView } = await import("./robot");
    const link = { text: "arm in a reflex", state: "warning" as const, title: "The Franka arm at a:1 stopped in a reflex" };
    expect(linkView({ link, driven_by: null })).toEqual(link);
    expect(linkView({ link: null, driven_by: "cell-2 (host b, pid 7)" })).toMatchObject({ text: "driven elsewhere", state: "warning" });
    expect(linkView({ link: null, driven_by: null })).toMatchObject({ state: "disconnected" });
  });

  it("tells silc's own stops from the robot's faults", async () => {
    const { robotState } = await import("./robot");
    const ended = (abort_reason: string | null, status = "aborted") => ({ number: 3, status, abort_reason });
    expect(robotState(true, undefined).state).toBe("running");
    expect(robotState(false, undefined)).toMatchObject({ state: "idle", text: "idle" });
    expect(robotState(false, ended(null, "completed")).state).toBe("idle");
    expect(robotState(false, ended("stopped by the operator"))).toMatchObject({ state: "holding", text: "holding" });
    // Stopped from another cell of the fleet: held too, and who says it.
    expect(robotState(false, ended("stopped by the operator at cell-b"))).toMatchObject({ state: "holding", why: expect.stringContaining("at cell-b") });
    const limit = robotState(false, ended("speed limit exceeded: 0.5031 m/s > 0.5000 m/s at s = 0.2889 m, t = 1.5950 s"));
    expect(limit).toMatchObject({ state: "holding", text: "held at a limit" });
    expect(limit.why).toContain("0.5031 m/s");
    expect(robotState(false, ended("robot fault: the arm stopped: libfranka: reflex"))).toMatchObject({ state: "fault", text: "fault" });
    expect(robotState(false, ended("link lost: no state from the arm for 100 ms")).state).toBe("fault");
    expect(robotState(false, ended(null, "interrupted")).state).toBe("fault");
    // The robot's own latest trial, of another session: held there too, and which.
    expect(robotState(false, { ...ended("stopped by the operator"), of: "two obstacles" })).toMatchObject({ state: "holding", why: expect.stringMatching(/^trial 3 of “two obstacles” stopped by the operator/) });
  });

  it("where no session is shown, says every robot and stops those that run", async () => {
    const { robotsAtAGlance } = await import("./robot");
    const run = (trial: number, session_name: string) => ({ session_id: 1, trial, session_name });
    expect(robotsAtAGlance([])).toMatchObject({ name: "no robot", state: "none", busy: [] });
    expect(robotsAtAGlance([{ name: "sim", kind: "sim", running: null }])).toMatchObject({ name: "sim (sim)", state: "idle", busy: [] });
    const two = robotsAtAGlance([
      { name: "sim", kind: "sim", running: null },
      { name: "arm", kind: "arm", running: run(4, "door seal") },
    ] as never);
    expect(two).toMatchObject({ name: "2 robots", state: "running", text: "running", busy: [1] });
    expect(two.why).toBe("arm runs trial 4 of “door seal”");
  });
});

describe("a change in words", () => {
  it("says every field old → new", () => {
    expect(describeFields([{ field: "learning_rate_m_n", from: 0.08, to: 0.12 }], ["scenario"])).toBe("λ (m/N) 0.08 → 0.12");
    expect(describeFields([{ field: "robustness.force_deadband_n", from: null, to: 0.3 }, { field: "impedance.mass_kg", from: 1, to: 2 }])).toBe("deadband (N) off → 0.3, m (kg) 1 → 2");
    expect(describeFields(undefined, ["scenario", "safety"])).toBe("changed scenario, safety");
  });
});

describe("a new session's name", () => {
  it("is the preset and the time, numbered where taken", () => {
    const at = new Date(2026, 11, 23, 9, 5);
    expect(proposeName("teach-one-obstacle", [], at)).toBe("teach-one-obstacle 09:05");
    expect(proposeName("teach-one-obstacle", ["teach-one-obstacle 09:05"], at)).toBe("teach-one-obstacle 09:05 (2)");
    expect(proposeName("teach-one-obstacle", ["teach-one-obstacle 09:05", "teach-one-obstacle 09:05 (2)"], at)).toBe("teach-one-obstacle 09:05 (3)");
    expect(proposeName("", [], at)).toBe("session 09:05");
  });
});

describe("an arm's reach", () => {
  it("is asked for the form's frame and tool, and said in words", () => {
    const v = (n: string) => ({ x_m: "-0.3", y_m: " ", z_m: "0.3", orientation: "normal", end: "" } as Record<string, string>)[n] ?? "";
    const q = reachQuery(v, 7);
    expect([q.get("accepted_path"), q.get("x_m"), q.has("y_m"), q.get("orientation"), q.has("end_joint")]).toEqual(["7", "-0.3", false, "normal", false]);
    expect(describeReach({ share: 1, reachable: 200, samples: 200, margin_rad: 0.4213, limiting_joint: "wrist_2_joint" })).toBe("reach: all of the path, 0.42 rad from the nearest joint limit (wrist_2_joint)");
    expect(describeReach({ share: 0.826, reachable: 165, samples: 200, first_unreachable_s_m: 0.2301 })).toBe("reach: 82 % of the path (165 of 200 points); the first point out at s = 0.230 m");
    // A tilt tolerance goes with the tool along the normal only, and the
    // lean it took is said.
    const tilted = (o: string, t: string) => reachQuery((n) => ({ orientation: o, tilt: t } as Record<string, string>)[n] ?? "", 7);
    expect(tilted("normal", " 10 ").get("tilt_tolerance_deg")).toBe("10");
    expect(tilted("fixed", "10").has("tilt_tolerance_deg")).toBe(false);
    expect(tilted("normal", "").has("tilt_tolerance_deg")).toBe(false);
    expect(describeReach({ share: 1, reachable: 200, samples: 200, margin_rad: 0.1, limiting_joint: "elbow_joint", max_tilt_deg: 2.5, max_tilt_at_s_m: 0.3817 })).toBe("reach: all of the path, 0.10 rad from the nearest joint limit (elbow_joint), the tool leaning up to 2.5° from the normal (at s = 0.382 m)");
    expect(describeReach({ share: 1, reachable: 200, samples: 200, max_tilt_deg: 0, max_tilt_at_s_m: 0 })).toBe("reach: all of the path");
  });
});

describe("the forms' fields", () => {
  it("each set a number the OpenAPI document describes, with the rule the form checks", async () => {
    const { numberRule } = await import("./schema");
    for (const [form, fields] of [["session-form", SESSION_FORM], ["params-form", PARAMS_FORM]] as const) {
      expect(Object.keys(fields).length, form).toBeGreaterThan(10);
      for (const [input, path] of Object.entries(fields)) expect(numberRule(path), `${form}: ${input} sets ${path}`).toBeDefined();
    }
    expect(numberRule("scenario.impedance.mass_kg")).toMatchObject({ exclusiveMinimum: 0, nullable: false });
    expect(numberRule("scenario.robustness.in_trial_feedback")).toMatchObject({ minimum: 0, maximum: 1, nullable: true });
    expect(numberRule("overrides.rate_hz")).toMatchObject({ minimum: 10, maximum: 100000 });
    expect(numberRule("scenario.iterations")).toMatchObject({ integer: true, minimum: 1 });
    expect(numberRule("scenario.path")).toBeUndefined();
    expect(numberRule("scenario.no_such_field")).toBeUndefined();
  });
});

describe("roles", () => {
  it("each role may do what the one before it may, and no more", () => {
    expect(allows("viewer", undefined)).toBe(true);
    expect(allows("viewer", "operator")).toBe(false);
    expect(allows("operator", "operator")).toBe(true);
    expect(allows("operator", "engineer")).toBe(false);
    expect(allows("admin", "engineer")).toBe(true);
    expect(allows("engineer", "admin")).toBe(false);
    expect(allows("admin", "superuser")).toBe(false);
  });
});

describe("library and audit", () => {
  it("the URL names the page", () => {
    expect(currentView("?view=library&q=glue")).toBe("library");
    expect(currentView("?view=audit")).toBe("audit");
    expect(currentView("?session=3")).toBe("session");
    expect(currentView("?view=../../etc")).toBe("session");
  });
  it("an event says what was done", () => {
    expect(describeEvent({ kind: "accept", detail: { version: 2, trial: 5 } })).toBe("accepted path v2");
    expect(describeEvent({ kind: "stop_requested", detail: { trial: 3, station: "cell-b", by: "ana" } })).toBe("stopped trial 3 from cell-b");
    expect(describeEvent({ kind: "trial_ended", detail: { trial: 1, status: "aborted" } })).toBe("trial 1 ended (aborted)");
    expect(describeEvent({ kind: "something_new", detail: null })).toBe("something new");
    // A rename or an archive is said as what it was, not as parameters.
    const change = (changed: string[], status = "active") => describeEvent({ kind: "parameters", detail: { changed, before: { status, name: "old" } } });
    expect(change(["status"])).toBe("archived the session");
    expect(change(["status"], "archived")).toBe("made the session active again");
    expect(change(["name"])).toBe("renamed it (was “old”)");
    expect(change(["status", "scenario"], "archived")).toBe("made the session active again; changed the parameters");
    expect(change(["scenario"])).toBe("changed the parameters");
    expect(describeEvent({ kind: "trial_ended", detail: { trial: 3, status: "aborted", reason: "stopped by the operator" } })).toBe("trial 3 ended (aborted: stopped by the operator)");
    // The tuner's own change (auto), and a tuning a person applied.
    expect(describeEvent({ kind: "parameters", detail: { changed: ["scenario"], by: { tuner: { tuning: 2, trial: 1 } } } })).toBe("applied its recommendation from trial 1");
    expect(describeEvent({ kind: "parameters", detail: { changed: ["scenario"], by: { tuning: { tuning: 2, trial: 4 } } } })).toBe("applied the tuning from trial 4");
    expect(describeEvent({ kind: "tuning", detail: { tuning: 2, trial: 1, status: "refused", reason: "too little excitation" } })).toBe("the tuner on trial 1: refused (too little excitation)");
  });
});
