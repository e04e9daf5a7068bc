// What a field left unset (`null`) means where it is not "off": the one
// place the page says so (the forms fill it in, the history and the tuner
// name it). The in-trial feedback's share unset is the paper's, 1: all of
// it; its "off" is 0, none.

/** What `null` means at a field, by the end of its path. */
const UNSET: Record<string, { value: number; words: string }> = {
  "robustness.in_trial_feedback": { value: 1, words: "1 (the paper's)" },
};

/** What `null` means at `path` (`scenario.robustness.in_trial_feedback`, `robustness.in_trial_feedback`), where it is not "off". */
export function unsetMeaning(path: string): { value: number; words: string } | undefined {
  const key = Object.keys(UNSET).find((k) => path === k || path.endsWith(`.${k}`));
  return key === undefined ? undefined : UNSET[key];
}
