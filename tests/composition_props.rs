//! Property test: random chains of user components — flux caps, sources, sinks, and
//! components that break the rules (a change of `h` without a ledger entry, a NaN written into
//! a field not declared, sand cut below the ground, a bad ledger) — in random positions of the
//! standard model, inside the transport chain and after the relaxation. Every step either
//! balances the ledger to 1e-12 of the volume with every field finite, or is refused with an
//! error that names the offending component.

use dunefield::standard::{AFTER_RELAXATION, StandardParams, standard_model};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::{Error, Field, Ledger, Model, Role, State, StepInfo};
use proptest::prelude::*;

/// What a user component does.
#[derive(Debug, Clone, Copy)]
enum Kind {
    /// Holds every face flux at most `0.5 ×` the largest (transport; honest).
    Cap,
    /// Adds a layer over the step, with its ledger (source; honest).
    Source,
    /// Removes up to half the sand of every cell, with its ledger (source; honest).
    Sink,
    /// Adds sand without a ledger entry (claims to be transport).
    Liar,
    /// Writes NaN into `tau_y`, which it did not declare.
    Vandal,
    /// Cuts one cell below the ground and reports it as removed.
    Digger,
    /// Reports a negative volume.
    BadLedger,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Cap => "cap",
            Kind::Source => "source",
            Kind::Sink => "sink",
            Kind::Liar => "liar",
            Kind::Vandal => "vandal",
            Kind::Digger => "digger",
            Kind::BadLedger => "bad ledger",
        }
    }
    fn honest(self) -> bool {
        matches!(self, Kind::Cap | Kind::Source | Kind::Sink)
    }
    fn is_source(self) -> bool {
        matches!(
            self,
            Kind::Source | Kind::Sink | Kind::Digger | Kind::BadLedger
        )
    }
}

struct User {
    kind: Kind,
    /// The evaluation at which a dishonest component misbehaves.
    fire: usize,
    calls: usize,
}

impl Model for User {
    fn name(&self) -> &'static str {
        self.kind.name()
    }
    fn role(&self) -> Role {
        if self.kind.is_source() {
            Role::Source
        } else {
            Role::Transport
        }
    }
    fn reads(&self) -> &[Field] {
        match self.kind {
            Kind::Cap => &[Field::Flux],
            _ => &[],
        }
    }
    fn writes(&self) -> &[Field] {
        match self.kind {
            Kind::Cap | Kind::Vandal | Kind::Liar => &[Field::Flux],
            _ => &[Field::Surface],
        }
    }
    fn step(&mut self, state: &mut State, dt: f64) -> Result<StepInfo, Error> {
        let fire = self.calls == self.fire;
        self.calls += 1;
        let area = state.grid().cell_area();
        let ledger = match self.kind {
            Kind::Cap => {
                let m = 0.5 * state.qx.iter().fold(0.0f64, |m, q| m.max(q.abs()));
                state.qx.mapv_inplace(|q| q.clamp(-m, m));
                Ledger::default()
            }
            Kind::Source => {
                let rate = 1e-8;
                state.h.mapv_inplace(|h| h + rate * dt);
                Ledger::from_net(rate * dt * area * state.grid().cells() as f64)
            }
            Kind::Sink => {
                let mut removed = 0.0;
                for (h, &g) in state.h.iter_mut().zip(state.ground.iter()) {
                    let take = 0.5 * (*h - g);
                    *h -= take;
                    removed += take * area;
                }
                Ledger {
                    volume_in: 0.0,
                    volume_out: removed,
                }
            }
            Kind::Liar if fire => {
                state.h[[0, 7]] += 1e-3;
                Ledger::default()
            }
            Kind::Vandal if fire => {
                state.tau_y[[0, 9]] = f64::NAN;
                Ledger::default()
            }
            Kind::Digger if fire => {
                let (h, g) = (state.h[[0, 11]], state.ground[[0, 11]]);
                state.h[[0, 11]] = g - 0.1;
                Ledger {
                    volume_in: 0.0,
                    volume_out: (h - (g - 0.1)) * area,
                }
            }
            Kind::BadLedger if fire => Ledger {
                volume_in: 0.0,
                volume_out: -5.0,
            },
            _ => Ledger::default(),
        };
        Ok(StepInfo::with_ledger(ledger))
    }
}

fn kinds() -> impl Strategy<Value = Kind> {
    prop_oneof![
        Just(Kind::Cap),
        Just(Kind::Source),
        Just(Kind::Sink),
        Just(Kind::Liar),
        Just(Kind::Vandal),
        Just(Kind::Digger),
        Just(Kind::BadLedger),
    ]
}

/// Insertion points of the standard model: inside the transport chain after each part
/// (indices 0–3), or after the relaxation (4).
const PLACES: [&str; 5] = ["wind", "bubble", "shear", "saltation", AFTER_RELAXATION];

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn every_step_balances_or_names_the_offender(
        users in proptest::collection::vec((kinds(), 0usize..8, 0usize..4), 1..4),
        open in any::<bool>(),
        steps in 1usize..4,
    ) {
        let kind = if open { BoundaryKind::Open } else { BoundaryKind::Periodic };
        let grid = Grid::profile(64, 1.0, kind).unwrap();
        let mut state = State::flat(&grid, 0.3).unwrap().with_hill(30.0, 0.0, 1.5, 6.0).unwrap();
        let params = StandardParams { influx: if open { 0.004 } else { 0.0 }, ..StandardParams::default() };
        let mut model = standard_model(&grid, &params).unwrap();
        let mut names = Vec::new();
        for &(kind, place, fire) in &users {
            // Half the draws after the relaxation, where every role may sit.
            let place = place.min(4);
            model.insert_after(PLACES[place], User { kind, fire, calls: 0 }).unwrap();
            names.push((kind, place));
        }
        match model.init(&state) {
            Ok(()) => {
                // Only transport components were put inside the transport chain.
                prop_assert!(names.iter().all(|&(k, p)| p == 4 || !k.is_source()));
            }
            Err(Error::ChainRole { component, .. }) => {
                // The first source inside the transport chain, in chain order: one of those
                // put there.
                prop_assert!(names.iter().any(|&(k, p)| p < 4 && k.is_source() && k.name() == component),
                    "{} named, chain {:?}", component, names);
                return Ok(());
            }
            Err(e) => return Err(TestCaseError::fail(format!("init: {e}"))),
        }
        for _ in 0..steps {
            let before = state.sand_volume();
            let dt = model.stable_dt(&state).unwrap();
            match model.step(&mut state, dt) {
                Ok(info) => {
                    let change = state.sand_volume() - before;
                    prop_assert!((change - info.ledger.net()).abs() <= 1e-12 * before.max(1.0),
                        "change {} ledger {}", change, info.ledger.net());
                    prop_assert!(state.validate().is_ok());
                }
                Err(e) => {
                    let named = match &e {
                        Error::Unbalanced { component, .. }
                        | Error::NonFiniteInStep { component, .. }
                        | Error::BelowGroundInStep { component, .. }
                        | Error::BadLedger { component, .. } => *component,
                        other => return Err(TestCaseError::fail(format!("unexpected {other}"))),
                    };
                    let offender = names.iter().find(|&&(k, _)| k.name() == named);
                    prop_assert!(offender.is_some_and(|&(k, _)| !k.honest()),
                        "{} named, chain {:?}", named, names);
                    return Ok(());
                }
            }
        }
    }
}
