//! Drop atlas: each cell is what a single plan call says of its maneuver, cells refused by
//! the ψ reach bound are not solved, the result does not depend on the thread count or on how
//! the indices are split, the warm start follows its line of θ, limits give the shortest
//! fall of the planner's analysis, and bad grids are typed errors.

use std::sync::OnceLock;

use flatfall::atlas::{Atlas, AtlasError, AtlasSettings, Cell, Grid, Status, WarmStart};
use flatfall::planner::{self, Limits, Maneuver, PlanError, PlanOptions, Regularity};
use flatfall::watch::Watch;
use flatfall::Device;
use nalgebra::{Vector3, Vector4};

fn deg(x: f64) -> f64 {
    x.to_radians()
}

/// Sweep case 141 of the stress example under |θ| ≤ 70°: its range of ψ turns is bounded
/// (tests/planner.rs), so some release headings ψ are out of reach for D-monotone paths.
fn case_141() -> Maneuver {
    Maneuver {
        duration: 0.8122662295872565,
        start: Vector4::new(-0.150793088, -0.266432509, -0.052997672, 0.465485515),
        end: Vector4::new(-0.017752824, -0.034896572, -0.047753379, 0.995413234),
        start_rates: Vector3::new(-9.387121709980527e-6, 0.0014911793653635734, -0.036330245),
        end_rates: Vector3::new(0.02456887357866626, 0.03608500258704973, -0.048372022),
        start_accels: nalgebra::Vector2::zeros(),
        end_accels: nalgebra::Vector2::zeros(),
    }
}

/// Release headings −70°, −20° (out of reach) and 80° (planned in a few QPs) of case 141.
fn reach_atlas() -> Atlas {
    let m = case_141();
    Atlas {
        device: Device::paper_laptop(),
        template: m,
        grid: Grid {
            theta: vec![m.start[1]],
            phi: vec![m.start[2]],
            psi: vec![deg(-70.0), deg(-20.0), deg(80.0)],
            theta3: vec![m.start[3]],
        },
        limits: Limits {
            euler_margin: deg(20.0),
            ..Limits::default()
        },
        // 40 iterations are enough for the 80° cell and keep the plan calls on the others,
        // which solve before they refute, short.
        options: PlanOptions {
            regularity: Regularity::FlatInverse,
            max_iterations: 40,
            ..PlanOptions::default()
        },
        settings: AtlasSettings::default(),
    }
}

/// Table I reversed released at θ in {10°, 20°, 30°} and φ in {−20°, 20°}: the cells at
/// φ = −20° lie across D = 0 from the end (singular), the others plan in a few QPs.
fn table_atlas() -> Atlas {
    let m = Maneuver::paper_reversed();
    Atlas {
        device: Device::paper_laptop(),
        template: m,
        grid: Grid {
            theta: vec![deg(10.0), deg(20.0), deg(30.0)],
            phi: vec![deg(-20.0), deg(20.0)],
            psi: vec![m.start[0]],
            theta3: vec![m.start[3]],
        },
        limits: Limits::default(),
        options: PlanOptions::default(),
        settings: AtlasSettings::default(),
    }
}

fn table_cells() -> &'static Vec<Cell> {
    static CELLS: OnceLock<Vec<Cell>> = OnceLock::new();
    CELLS.get_or_init(|| table_atlas().run().unwrap().cells)
}

/// Equal, NaN equal to NaN (the figures of cells that did not plan).
fn same(a: &Cell, b: &Cell) -> bool {
    let eq = |x: f64, y: f64| x == y || (x.is_nan() && y.is_nan());
    a.status == b.status
        && a.condition == b.condition
        && a.qp_solves == b.qp_solves
        && (0..3).all(|i| eq(a.peak_speeds[i], b.peak_speeds[i]))
        && (0..3).all(|i| eq(a.peak_accels[i], b.peak_accels[i]))
        && eq(a.energy, b.energy)
        && eq(a.min_abs_d, b.min_abs_d)
        && eq(a.shortest_fall, b.shortest_fall)
}

#[test]
fn each_cell_is_what_a_plan_call_says_of_its_maneuver() {
    let atlas = table_atlas();
    let cells = table_cells();
    assert_eq!(cells.len(), 6);
    let mut planned = 0;
    for (i, c) in cells.iter().enumerate() {
        let m = atlas.maneuver(i);
        let p = atlas.grid.posture(i);
        assert_eq!(m.start, p);
        assert_eq!((m.end, m.start_rates, m.duration), {
            let t = atlas.template;
            (t.end, t.start_rates, t.duration)
        });
        match planner::plan(&atlas.device, &m, &atlas.limits, &atlas.options) {
            Ok(plan) => {
                planned += 1;
                assert_eq!(c.status, Status::Planned, "cell {i}: {c:?}");
                assert_eq!(c.peak_speeds, plan.report.peak_speeds);
                assert_eq!(c.peak_accels, plan.report.peak_accels);
                assert_eq!(c.energy, plan.report.energy);
                assert_eq!(c.min_abs_d, plan.report.min_abs_d);
                assert_eq!(c.qp_solves, Some(plan.report.qp_solves));
                assert!(c.shortest_fall.is_nan());
            }
            Err(e) => {
                assert_eq!(e.condition(), "input_transform", "cell {i}: {e}");
                assert_eq!(c.status, Status::Singular);
                assert_eq!(c.condition, "input_transform");
                assert_eq!(c.qp_solves, Some(0));
                assert!(c.peak_speeds.iter().all(|x| x.is_nan()) && c.energy.is_nan());
                assert!(c.min_abs_d.is_nan());
            }
        }
    }
    assert_eq!(planned, 3);
    // Row-major over (θ, φ, ψ, θ3): cell 1 is θ = 10°, φ = 20°.
    assert_eq!(atlas.grid.unravel(1), [0, 1, 0, 0]);
    assert_eq!(atlas.grid.posture(3)[1], deg(20.0));
    assert_eq!(cells[1].status, Status::Planned);
    assert_eq!(cells[0].status, Status::Singular);
}

#[test]
fn the_result_does_not_depend_on_threads_or_order() {
    let atlas = table_atlas();
    let whole = table_cells();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let serial = one.install(|| atlas.run()).unwrap().cells;
    assert!(whole.iter().zip(&serial).all(|(a, b)| same(a, b)));
    // Any indices in any order: each cell as in the whole.
    let order = [5, 0, 3, 3, 2];
    let watch = Watch::default();
    let some = atlas.run_indices_watched(&order, &watch).unwrap();
    assert_eq!(watch.done(), order.len());
    for (&i, c) in order.iter().zip(&some) {
        assert!(same(c, &whole[i]), "cell {i}");
    }
}

#[test]
fn cells_outside_the_psi_reach_bound_are_not_solved() {
    let atlas = reach_atlas();
    let r = atlas.run().unwrap();
    let status: Vec<Status> = r.cells.iter().map(|c| c.status).collect();
    assert_eq!(
        status,
        [
            Status::PsiUnreachable,
            Status::PsiUnreachable,
            Status::Planned
        ]
    );
    for (i, c) in r.cells.iter().enumerate() {
        let m = atlas.maneuver(i);
        let reach = planner::psi_reach(&atlas.device, &m, &atlas.limits).unwrap();
        if c.status == Status::PsiUnreachable {
            assert!(!reach.reachable(), "{reach:?}");
            assert_eq!(c.qp_solves, Some(0));
            assert_eq!(c.condition, "psi_turn");
            if i == 1 {
                // The plan call solves first and then refutes the turn by the same bound.
                let e = planner::plan(&atlas.device, &m, &atlas.limits, &atlas.options);
                assert_eq!(e.unwrap_err().condition(), "psi_turn");
            }
        } else {
            assert!(reach.reachable());
            let p = planner::plan(&atlas.device, &m, &atlas.limits, &atlas.options).unwrap();
            assert_eq!(c.peak_speeds, p.report.peak_speeds);
            assert_eq!(c.qp_solves, Some(p.report.qp_solves));
            assert!(p.report.qp_solves > 0);
        }
    }
    assert_eq!(r.counts()[Status::PsiUnreachable.code() as usize], 2);
    assert!((r.coverage() - 1.0 / 3.0).abs() < 1e-15);
    // Under regularity Auto the plan call falls back on D of one sign, for which the bound
    // says nothing: the cell is solved (and, when that fails too, refused as the plan call
    // refuses it: with the first failure, here the bound's).
    let auto = Atlas {
        options: PlanOptions {
            max_iterations: 5,
            ..PlanOptions::default()
        },
        ..reach_atlas()
    };
    let c = auto.cell(0);
    assert_eq!(c.qp_solves, None, "{c:?}");
    let e = planner::plan(&auto.device, &auto.maneuver(0), &auto.limits, &auto.options);
    assert_eq!(c.condition, e.unwrap_err().condition());
}

#[test]
fn the_warm_start_follows_the_line_of_theta() {
    let atlas = Atlas {
        settings: AtlasSettings {
            warm_start: WarmStart::AlongTheta,
        },
        ..table_atlas()
    };
    let warm = atlas.run().unwrap().cells;
    // The line φ = 20°: cells 1, 3, 5 in order of θ; cell 1 cold, each next one from the
    // plan before it.
    let opts = &atlas.options;
    let mut prev: Option<Vec<f64>> = None;
    for i in [1, 3, 5] {
        let m = atlas.maneuver(i);
        let p =
            planner::plan_warm(&atlas.device, &m, &atlas.limits, opts, prev.as_deref()).unwrap();
        assert_eq!(warm[i].peak_speeds, p.report.peak_speeds, "cell {i}");
        assert_eq!(warm[i].qp_solves, Some(p.report.qp_solves), "cell {i}");
        prev = Some(p.coefficients);
    }
    assert!(same(&warm[1], &table_cells()[1]));
    // Whole lines in any order and on one thread: the same cells.
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let lines = [1, 3, 5, 0, 2, 4];
    let again = one
        .install(|| atlas.run_indices_watched(&lines, &Watch::default()))
        .unwrap();
    for (&i, c) in lines.iter().zip(&again) {
        assert!(same(c, &warm[i]), "cell {i}");
    }
}

#[test]
fn speed_limits_give_the_shortest_fall_of_the_planners_analysis() {
    let m = Maneuver::paper_reversed();
    let limits = Limits::default().with_rotor_speed(60.0);
    let atlas = Atlas {
        limits,
        grid: Grid {
            theta: vec![m.start[1]],
            phi: vec![m.start[2]],
            psi: vec![m.start[0]],
            theta3: vec![m.start[3]],
        },
        ..table_atlas()
    };
    let c = atlas.cell(0);
    let e = planner::plan(&atlas.device, &m, &limits, &atlas.options).unwrap_err();
    let PlanError::SpeedLimit(r) = e else {
        panic!("{e}")
    };
    assert_eq!(c.status, Status::SpeedLimit);
    assert_eq!(c.shortest_fall, r.min_duration);
    assert!(c.shortest_fall > 50.0 && c.peak_speeds[0].is_nan(), "{c:?}");
    assert_eq!(c.qp_solves, None);
}

#[test]
fn from_rest_keeps_every_rate_zero_and_drops_give_their_fall() {
    let end = Vector4::new(0.0, 0.0, 0.0, deg(15.0));
    let t = Maneuver::duration_for_drop(1.5);
    let grid = Grid {
        theta: vec![deg(-20.0)],
        phi: vec![deg(15.0)],
        psi: vec![deg(25.0)],
        theta3: vec![deg(30.0)],
    };
    let atlas = Atlas::from_rest(Device::paper_laptop(), end, t, grid);
    let m = atlas.maneuver(0);
    assert_eq!(
        m,
        Maneuver::from_rest(
            t,
            Vector4::new(deg(25.0), deg(-20.0), deg(15.0), deg(30.0)),
            end
        )
    );
    assert!((t - (2.0 * 1.5 / 9.81f64).sqrt()).abs() < 1e-15);
}

#[test]
fn bad_grids_are_typed_errors_naming_the_axis() {
    let with = |f: &dyn Fn(&mut Grid)| {
        let mut a = table_atlas();
        f(&mut a.grid);
        a.validate().unwrap_err()
    };
    type Edit<'a> = &'a dyn Fn(&mut Grid);
    let cases: [(Edit, &str); 4] = [
        (&|g| g.phi.clear(), "the grid's phi axis has no values"),
        (
            &|g| g.theta3[0] = f64::NAN,
            "the grid's theta3 axis holds NaN",
        ),
        // 30 (degrees meant as radians) is beyond a turn.
        (
            &|g| g.theta.push(30.0),
            "the grid's theta value 1718.873385 deg",
        ),
        (
            &|g| g.psi[0] = f64::INFINITY,
            "the grid's psi axis holds inf",
        ),
    ];
    for (f, text) in cases {
        let e = with(f);
        assert!(
            matches!(e, AtlasError::InvalidInput { what: "grid", .. })
                && e.to_string().contains(text),
            "{e}"
        );
    }
    let e = table_atlas()
        .run_indices_watched(&[6], &Watch::default())
        .unwrap_err();
    assert!(
        e.to_string()
            .contains("cell index 6 is outside the grid's 6 cells"),
        "{e}"
    );
    // Cancelled before it starts: no cell runs.
    let watch = Watch::default();
    watch.cancel();
    let e = table_atlas()
        .run_indices_watched(&[0, 1], &watch)
        .unwrap_err();
    assert_eq!(e, AtlasError::Cancelled { done: 0 });
}

#[test]
fn status_codes_are_their_place_in_the_list() {
    for (k, s) in Status::ALL.iter().enumerate() {
        assert_eq!(s.code() as usize, k);
    }
    let names: Vec<&str> = Status::ALL.iter().map(|s| s.name()).collect();
    assert_eq!(
        names,
        [
            "planned",
            "refused_precheck",
            "singular",
            "psi_unreachable",
            "speed_limit",
            "actuator_limits",
            "not_converged",
            "invalid"
        ]
    );
}
