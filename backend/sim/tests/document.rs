//! A scenario is one flat document made of its parts, each field defined
//! once: the teaching session's and the simulated world's fields are
//! disjoint, make up the scenario's together with its pace, and the
//! document splits into its parts and joins back unchanged — for every
//! preset, and for arbitrary values of every kind of field.

use std::collections::BTreeSet;

use proptest::prelude::*;
use serde_json::Value;
use silc_learner::{
    Impedance, PlannedSpeed, Robustness, SESSION_FIELDS, SafetyConfig, SpatialFunction,
    TeachingSession,
};
use silc_sim::{
    BUILT_IN, HumanPace, Realism, ScenarioConfig, ScriptedPush, SpeedProfile, WORLD_FIELDS,
    WorldSpec, built_in,
};

/// The keys of an object.
fn keys(v: &Value) -> BTreeSet<String> {
    v.as_object().unwrap().keys().cloned().collect()
}

/// `doc` with only `fields` kept.
fn only(doc: &Value, fields: &[&str]) -> Value {
    let mut map = doc.as_object().unwrap().clone();
    map.retain(|k, _| fields.contains(&k.as_str()));
    Value::Object(map)
}

/// Everything that must hold of one scenario and its document.
fn holds(c: &ScenarioConfig) -> Result<(), TestCaseError> {
    let doc = serde_json::to_value(c).unwrap();
    // The document reads back as the scenario, and as its parts.
    prop_assert_eq!(
        &serde_json::from_value::<ScenarioConfig>(doc.clone()).unwrap(),
        c
    );
    let (session, world) = c.clone().into_parts();
    prop_assert_eq!(
        &ScenarioConfig::from_parts(session.clone(), world.clone()).unwrap(),
        c
    );
    prop_assert_eq!(&c.session(), &session);
    prop_assert_eq!(&c.world_spec(), &world);
    // The pace is the session's where it is a plan, the world's where it
    // is a person's; never both's.
    prop_assert_eq!(session.speed.is_some(), c.speed.planned().is_some());
    prop_assert_eq!(world.speed.is_some(), c.speed.persons().is_some());
    // Each part's own document is the flat one's fields of that part.
    let persons = c.speed.persons().is_some();
    let session_doc = serde_json::to_value(&session).unwrap();
    let mut world_fields: Vec<&str> = WORLD_FIELDS.to_vec();
    let mut session_fields: Vec<&str> = SESSION_FIELDS.to_vec();
    if persons {
        world_fields.push("speed");
        session_fields.retain(|f| *f != "speed");
    }
    prop_assert_eq!(&session_doc, &only(&doc, &session_fields));
    prop_assert_eq!(
        &serde_json::to_value(&world).unwrap(),
        &only(&doc, &world_fields)
    );
    prop_assert_eq!(
        &serde_json::from_value::<TeachingSession>(only(&doc, &session_fields)).unwrap(),
        &session
    );
    prop_assert_eq!(
        &serde_json::from_value::<WorldSpec>(only(&doc, &world_fields)).unwrap(),
        &world
    );
    // A field of neither part is refused, named.
    let mut unknown = doc.as_object().unwrap().clone();
    unknown.insert("lamda".into(), Value::from(1));
    let e = serde_json::from_value::<ScenarioConfig>(Value::Object(unknown)).unwrap_err();
    prop_assert!(e.to_string().contains("unknown field `lamda`"), "{}", e);
    Ok(())
}

#[test]
fn the_session_and_the_world_share_no_field_and_make_the_scenario_with_its_pace() {
    let session: BTreeSet<&str> = SESSION_FIELDS.iter().copied().collect();
    let world: BTreeSet<&str> = WORLD_FIELDS.iter().copied().collect();
    assert!(
        session.is_disjoint(&world),
        "{:?}",
        session.intersection(&world)
    );
    // Every field of a scenario, written out: a preset with every optional
    // field given.
    let mut c = built_in("surface-realistic").unwrap();
    c.initial_path_m = Some(vec![SpatialFunction::constant(0.0)]);
    c.safety = Some(SafetyConfig::collaborative());
    c.robot_impedance = Some(Impedance::PAPER_SURFACE);
    c.pushes = vec![ScriptedPush::tap(1, 0.1, 2.0)];
    let doc = serde_json::to_value(&c).unwrap();
    let all: BTreeSet<&str> = session.union(&world).copied().collect();
    assert_eq!(keys(&doc), all.iter().map(|s| (*s).to_owned()).collect());
}

#[test]
fn every_preset_splits_into_its_parts_and_joins_back() {
    for name in BUILT_IN {
        holds(&built_in(name).unwrap()).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![-1e3..1e3f64, Just(0.0), 1e-9..1e-3f64]
}

fn maybe() -> impl Strategy<Value = Option<f64>> {
    prop::option::of(1e-6..10.0f64)
}

fn pace() -> impl Strategy<Value = SpeedProfile> {
    prop_oneof![
        (finite(), finite())
            .prop_map(|(a_m_s, b_m_s)| PlannedSpeed::Linear { a_m_s, b_m_s }.into()),
        (1e-3..2.0f64).prop_map(|speed_m_s| PlannedSpeed::Constant { speed_m_s }.into()),
        prop::collection::vec(1e-3..2.0f64, 1..5)
            .prop_map(|speeds_m_s| PlannedSpeed::Table { speeds_m_s }.into()),
        (1e-3..2.0f64, 0.0..0.9f64, 0.0..1.0f64, any::<u64>()).prop_map(|(n, v, p, seed)| {
            HumanPace {
                nominal_m_s: n,
                variation: v,
                pause_probability: p,
                seed,
            }
            .into()
        }),
    ]
}

fn robustness() -> impl Strategy<Value = Robustness> {
    (
        maybe(),
        maybe(),
        maybe(),
        maybe(),
        maybe(),
        maybe(),
        maybe(),
        maybe(),
    )
        .prop_map(|(q, m, d, s, t, f, l, g)| Robustness {
            q_filter_m: q,
            max_change_per_trial_m: m,
            force_deadband_n: d,
            soft_start_m: s,
            force_tare_s: t,
            in_trial_feedback: f,
            learning_lead_s: l,
            gain_decay_after_trials: g,
        })
}

fn realism() -> impl Strategy<Value = Realism> {
    (0.0..0.05f64, maybe(), finite(), maybe()).prop_map(|(l, b, f, p)| Realism {
        latency_s: l,
        controller_bandwidth_hz: b,
        force_bias_n: f,
        force_lowpass_hz: p,
    })
}

prop_compose! {
    fn scenario()(
        preset in 0..BUILT_IN.len(),
        name in "[a-z -]{0,12}",
        rate in 1e-4..1.0f64,
        impedance in (1e-3..50.0f64, 1e-3..500.0f64, 1e-3..500.0f64),
        cell in 1e-4..1e-2f64,
        rate_hz in 10.0..5000.0f64,
        fd in prop::collection::vec(finite().prop_map(SpatialFunction::constant), 0..2),
        initial in prop::option::of(prop::collection::vec(finite().prop_map(SpatialFunction::constant), 1..2)),
        safety in prop::option::of(Just(SafetyConfig::collaborative())),
        robustness in robustness(),
        speed in pace(),
        iterations in 1..50usize,
        noise in 0.0..1.0f64,
        seed in any::<u64>(),
        robot in prop::option::of((1e-3..50.0f64, 1e-3..500.0f64, 1e-3..500.0f64)),
        realism in realism(),
        pushes in prop::collection::vec((1..10usize, 0.0..1.0f64, finite()), 0..3),
    ) -> ScenarioConfig {
        let mut c = built_in(BUILT_IN[preset]).unwrap();
        let imp = |(m, c, k): (f64, f64, f64)| Impedance { mass_kg: m, damping_n_s_m: c, stiffness_n_m: k };
        c.name = name;
        c.learning_rate_m_n = rate;
        c.impedance = imp(impedance);
        c.grid_cell_m = cell;
        c.rate_hz = rate_hz;
        c.desired_force_n = fd;
        c.initial_path_m = initial;
        c.safety = safety;
        c.robustness = robustness;
        c.speed = speed;
        c.iterations = iterations;
        c.force_noise_n = noise;
        c.seed = seed;
        c.robot_impedance = robot.map(imp);
        c.realism = realism;
        c.pushes = pushes.into_iter().map(|(t, s, f)| ScriptedPush::tap(t, s, f)).collect();
        c
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn any_scenario_splits_into_its_parts_and_joins_back(c in scenario()) {
        holds(&c)?;
    }
}
