// The learner's in-trial feedback share and phase lead in the forms: their
// checks, where a refusal naming them goes, and the bodies sent.

import { describe, expect, it } from "vitest";
import { checkInputs, describeFields, fieldLabel, inputFor, newSessionBody, paramInputs, paramsPatch, plainMessage, presetInputs } from "./requests";
import { PARAMS_FORM, SESSION_FORM } from "./forms.test-support";

/** The message of the one input `name` of the form `fields` given `raw`. */
const checkOne = (fields: Record<string, string>, name: string, raw: string) => checkInputs(() => raw, { [name]: fields[name] })[name];

/** The surface-realistic preset, as the server sends it (the fields the form reads). */
const realistic = {
  name: "surface-realistic", description: "a real cell pressing on a surface",
  scenario: {
    path: { points: [[0.5, 0], [0.9, 0]] }, learning_rate_m_n: 0.004, impedance: { mass_kg: 2, damping_n_s_m: 300, stiffness_n_m: 300 },
    desired_force_n: [{ kind: "constant", value: 5 }],
    robustness: { q_filter_m: 0.3, max_change_per_trial_m: 0.04, force_deadband_n: 0.15, soft_start_m: 0.02, force_tare_s: null, in_trial_feedback: 0, learning_lead_s: 0.02, gain_decay_after_trials: 5 },
  },
};

describe("the in-trial feedback share", () => {
  const check = (raw: string) => checkOne(SESSION_FORM, "in_trial_feedback", raw);
  it("takes 0 to 1 (0 and 1 included), off or empty", () => {
    for (const ok of ["0", "0.5", "1", " 1 ", "off", "", "0.0"]) expect(check(ok), ok).toBeUndefined();
  });
  it("refuses what is outside 0 to 1 or not a number, in plain words naming the field", () => {
    for (const bad of ["1.5", "-0.1", "abc", "1e3", "Infinity"]) {
      expect(check(bad), bad).toBe("in-trial feedback (0–1) must be a number from 0 to 1, or off");
    }
  });
  it("is checked in both forms alike, the lead as a positive number or off", () => {
    for (const raw of ["1.5", "0.5", "off", "x"]) {
      expect(checkOne(PARAMS_FORM, "in_trial_feedback", raw), raw).toBe(checkOne(SESSION_FORM, "in_trial_feedback", raw));
      expect(checkOne(PARAMS_FORM, "lead_s", raw), raw).toBe(checkOne(SESSION_FORM, "lead_s", raw));
    }
    expect(checkOne(PARAMS_FORM, "lead_s", "0")).toBe("lead (s) must be greater than 0, or off");
  });
});

describe("the learning lead", () => {
  const check = (raw: string) => checkOne(SESSION_FORM, "lead_s", raw);
  it("takes seconds above 0 up to 1, or off", () => {
    for (const ok of ["0.02", "1", "off", ""]) expect(check(ok), ok).toBeUndefined();
    expect(check("0")).toBe("lead (s) must be greater than 0, or off");
    expect(check("-1")).toBe("lead (s) must be greater than 0, or off");
    expect(check("2")).toBe("lead (s) must be at most 1, or off");
    expect(check("x")).toBe("lead (s) needs a number, or off");
  });
});

describe("a refusal naming them", () => {
  it("goes to their inputs in both forms", () => {
    expect(inputFor("scenario.robustness.in_trial_feedback", SESSION_FORM)).toBe("in_trial_feedback");
    expect(inputFor("scenario.robustness.learning_lead_s", SESSION_FORM)).toBe("lead_s");
    expect(inputFor("overrides.robustness.in_trial_feedback", PARAMS_FORM)).toBe("in_trial_feedback");
    expect(inputFor("overrides.robustness.learning_lead_s", PARAMS_FORM)).toBe("lead_s");
    expect(inputFor("scenario.robustness.learning_lead_s", PARAMS_FORM)).toBe("lead_s");
  });
  it("is said with the field's label", () => {
    expect(fieldLabel("scenario.robustness.in_trial_feedback")).toBe("in-trial feedback (0–1)");
    expect(fieldLabel("overrides.robustness.learning_lead_s")).toBe("lead (s)");
    expect(plainMessage("robustness.in_trial_feedback = 1.5 is out of range: must be between 0 and 1", "scenario.robustness.in_trial_feedback"))
      .toBe("in-trial feedback (0–1) must be between 0 and 1 (it was 1.5)");
    expect(plainMessage("robustness.learning_lead_s = 2 is out of range: must be at most 1", "overrides.robustness.learning_lead_s"))
      .toBe("lead (s) must be at most 1 (it was 2)");
  });
});

describe("the new-session form", () => {
  const filled = presetInputs(realistic as never, SESSION_FORM);
  const base: Record<string, string> = { ...filled, name: "pressing", robot_id: "1", preset: "surface-realistic", force_limit_n: "", accept_threshold_n: "" };
  const body = (edits: Record<string, string>) => newSessionBody((n) => ({ ...base, ...edits })[n] ?? "", SESSION_FORM, filled);
  it("fills in the preset's share (0 kept as 0) and lead", () => {
    expect(filled.in_trial_feedback).toBe("0");
    expect(filled.lead_s).toBe("0.02");
    const plain = presetInputs({ ...realistic, scenario: { ...realistic.scenario, robustness: { ...realistic.scenario.robustness, in_trial_feedback: null, learning_lead_s: null } } } as never, SESSION_FORM);
    // Unset, the share is the paper's (all of it), shown as 1; the lead off.
    expect([plain.in_trial_feedback, plain.lead_s]).toEqual(["1", "off"]);
  });
  it("sends nothing of them untouched: the preset's own stay", () => {
    expect(body({}).overrides).toBeUndefined();
  });
  it("sends only the one changed, off as null, 0 as 0", () => {
    expect(body({ in_trial_feedback: "0.5" }).overrides).toEqual({ robustness: { in_trial_feedback: 0.5 } });
    // Its off is none of it, 0.
    expect(body({ in_trial_feedback: "off" }).overrides).toEqual({ robustness: { in_trial_feedback: 0 } });
    expect(body({ lead_s: "0.05" }).overrides).toEqual({ robustness: { learning_lead_s: 0.05 } });
    expect(body({ lead_s: "off", deadband_n: "0.2" }).overrides).toEqual({ robustness: { force_deadband_n: 0.2, learning_lead_s: null } });
    // From a preset whose share is unset (1), 0 is a change, sent as 0.
    const off = { ...filled, in_trial_feedback: "1" };
    expect(newSessionBody((n) => ({ ...base, in_trial_feedback: "0" })[n] ?? "", SESSION_FORM, off).overrides).toEqual({ robustness: { in_trial_feedback: 0 } });
  });
});

describe("the parameters form", () => {
  const session = { scenario: realistic.scenario as never, accept_threshold_n: 0.05 };
  const was = paramInputs(session, PARAMS_FORM);
  it("shows the session's share and lead", () => {
    expect(was.in_trial_feedback).toBe("0");
    expect(was.lead_s).toBe("0.02");
    expect(paramsPatch((n) => was[n], was, PARAMS_FORM)).toBeNull();
  });
  it("sends the share or the lead alone when it changed (the server keeps the others)", () => {
    const share: Record<string, string> = { ...was, in_trial_feedback: "1" };
    expect(paramsPatch((n) => share[n], was, PARAMS_FORM)).toEqual({ overrides: { robustness: { in_trial_feedback: 1 } } });
    const lead: Record<string, string> = { ...was, lead_s: "off" };
    expect(paramsPatch((n) => lead[n], was, PARAMS_FORM)).toEqual({ overrides: { robustness: { learning_lead_s: null } } });
    // Another tool changed: the share's 0 and the lead are not sent.
    const other: Record<string, string> = { ...was, deadband_n: "off" };
    expect(paramsPatch((n) => other[n], was, PARAMS_FORM)).toEqual({ overrides: { robustness: { force_deadband_n: null } } });
  });
});

describe("the gain decay", () => {
  it("is a positive number of trials or off, in both forms, and maps back from the server's field", () => {
    expect(checkOne(SESSION_FORM, "decay_after", "off")).toBeUndefined();
    expect(checkOne(PARAMS_FORM, "decay_after", "-2")).toMatch(/must be greater than 0, or off/);
    expect(inputFor("overrides.robustness.gain_decay_after_trials", PARAMS_FORM)).toBe("decay_after");
    expect(fieldLabel("overrides.robustness.gain_decay_after_trials")).toBe("gain decay after (trials)");
    expect(checkOne(PARAMS_FORM, "decay_after", "0")).toMatch(/gain decay after \(trials\) must be greater than 0/);
  });
});

describe("the history", () => {
  it("names what an unset share means: the paper's 1, not off", () => {
    expect(describeFields([{ field: "robustness.in_trial_feedback", from: null, to: 0 }])).toBe("in-trial feedback (0–1) 1 (the paper's) → 0");
    expect(describeFields([{ field: "robustness.learning_lead_s", from: 0.02, to: null }])).toMatch(/ 0\.02 → off$/);
  });
});
