//! Chooses the field model of the intercepting controller on a validation
//! suite, never the held-out one: its mean steps behind the oracle over the
//! suite, the fields within 2 steps and the worst, for the library's two
//! controllers ([`dynamics::intercept_heading`], the last estimate taken as
//! uniform; [`dynamics::intercept_heading_along_path`], the field fitted
//! along the path where the last two slopes agree and the plan replanned
//! once), run as the sweep runs them, and for the alternatives tried here
//! one episode at a time: the slopes tested at other tolerances or not at
//! all, or limited (minmod), the fitted field replanned 3 or 6 times, capped
//! at the largest magnitude measured, continued in time rather than space,
//! or turning rather than growing.
//!
//! ```sh
//! cargo run --release -p experiments --example field_model -- configs/validation.toml
//! ATTACK=1 cargo run --release -p experiments --example field_model -- configs/validation.toml
//! ```
//!
//! With `ATTACK` set, each is scored instead under pushes of 0.5 in a
//! direction drawn every step (the random attacker's, seeded by the start)
//! in place of the field: the mean discounted return from the suite's
//! starts. A fit that reads the pushes as a field extrapolates them.
//!
//! The oracle's mean lengths are kept in the temporary directory
//! (`field_model-<suite name>.oracle`) and read from there on later runs.

use dynamics::{EnvConfig, State, Vehicle};
use experiments::{Intercept, PAPER_GAMMA, Policy, Suite, evaluate, oracle_suite};
use oracle::OracleOptions;
use rand::SeedableRng;

fn mean_length(lengths: impl Iterator<Item = u32>) -> f64 {
    let (sum, count) = lengths.fold((0.0, 0usize), |(s, n), l| (s + f64::from(l), n + 1));
    sum / count as f64
}

/// `[A_n, B_n]` for n = 1..=horizon.
fn coefficients(vehicle: &Vehicle, horizon: u32) -> Vec<[f64; 2]> {
    let q = 1.0 - vehicle.friction * vehicle.dt;
    let dt = vehicle.dt;
    let (mut alpha, mut beta, mut a, mut b) = (1.0, 0.0, 0.0, 0.0);
    let mut out = Vec::with_capacity(horizon as usize);
    for _ in 0..horizon {
        let (na, nb) = (a + dt * alpha, b + dt * beta);
        (alpha, beta) = (q * alpha, q * beta + dt);
        (a, b) = (na, nb);
        out.push([a, b]);
    }
    out
}

/// The uniform plan: (step index n, heading u, centre).
fn plan(s: &State, d: [f64; 2], coef: &[[f64; 2]], r: f64) -> (usize, [f64; 2]) {
    let mut best = (usize::MAX, f64::INFINITY, (s.x, s.y));
    for (i, &[a, b]) in coef.iter().enumerate() {
        if b <= 0.0 {
            continue;
        }
        let c = (s.x + a * s.vx + b * d[0], s.y + a * s.vy + b * d[1]);
        let gap = c.0.hypot(c.1) - b;
        if gap <= r {
            best = (i, gap, c);
            break;
        }
        if gap < best.1 {
            best = (i, gap, c);
        }
    }
    let c = best.2;
    let l = c.0.hypot(c.1);
    let u = if l > 0.0 {
        [-c.0 / l, -c.1 / l]
    } else {
        [0.0, 0.0]
    };
    (best.0, u)
}

#[derive(Clone, Copy)]
enum Model {
    Uniform,
    /// Linear along the last step's direction, magnitude capped at the largest seen.
    Linear {
        iterations: usize,
        cap: bool,
    },
    /// Linear along the path, its slope limited (minmod, per component)
    /// by the slope of the step before: zero where the two disagree in sign.
    Limited {
        iterations: usize,
        cap: bool,
    },
    /// Linear along the path where the last two slopes agree to within
    /// `tolerance` of the larger, uniform where they do not.
    Consistent {
        tolerance: f64,
    },
    /// Rotation (and log-magnitude change) per metre along the path.
    Rotating {
        iterations: usize,
    },
    /// Linear in time: the last step's change of the estimate, continued.
    Temporal {
        iterations: usize,
    },
}

struct Controller {
    vehicle: Vehicle,
    r: f64,
    coef: Vec<[f64; 2]>,
    model: Model,
    /// (position, estimate) of the previous steps, newest last.
    history: Vec<([f64; 2], [f64; 2])>,
    last_position: Option<[f64; 2]>,
}

impl Controller {
    fn heading(&mut self, s: &State, d: [f64; 2]) -> [f64; 2] {
        if let Some(p) = self.last_position {
            self.history.push((p, d));
        }
        self.last_position = Some([s.x, s.y]);
        let (n, mut u) = plan(s, d, &self.coef, self.r);
        let h = &self.history;
        if h.len() < 2 {
            return u;
        }
        if let Model::Temporal { iterations } = self.model {
            let d1 = d;
            let d0 = h[h.len() - 2].1;
            let g = [d1[0] - d0[0], d1[1] - d0[1]];
            let q = 1.0 - self.vehicle.friction * self.vehicle.dt;
            let mut n = n;
            for _ in 0..iterations {
                if n == usize::MAX {
                    break;
                }
                let steps = n + 1;
                let (mut sk, mut w) = (0.0, 0.0);
                for k in 0..steps {
                    let m = steps - k - 1;
                    let weight = if m == 0 {
                        0.0
                    } else {
                        (1.0 - q.powi(m as i32)) / (1.0 - q)
                    };
                    sk += weight * (k + 1) as f64;
                    w += weight;
                }
                if w <= 0.0 {
                    break;
                }
                let kbar = sk / w;
                let (n2, u2) = plan(
                    s,
                    [d1[0] + g[0] * kbar, d1[1] + g[1] * kbar],
                    &self.coef,
                    self.r,
                );
                n = n2;
                u = u2;
            }
            return u;
        }
        let (p1, d1) = h[h.len() - 1];
        let (p0, d0) = h[h.len() - 2];
        let step = [p1[0] - p0[0], p1[1] - p0[1]];
        let len = step[0].hypot(step[1]);
        if len < 1e-9 {
            return u;
        }
        let t = [step[0] / len, step[1] / len];
        let cap = d0[0].hypot(d0[1]).max(d1[0].hypot(d1[1]));
        let field: Box<dyn Fn([f64; 2]) -> [f64; 2]> = match self.model {
            Model::Uniform | Model::Temporal { .. } => return u,
            Model::Consistent { tolerance } => {
                let g1 = [(d1[0] - d0[0]) / len, (d1[1] - d0[1]) / len];
                if h.len() < 3 {
                    return u;
                }
                let (pm, dm) = h[h.len() - 3];
                let len0 = (p0[0] - pm[0]).hypot(p0[1] - pm[1]);
                if len0 < 1e-9 {
                    return u;
                }
                let g0 = [(d0[0] - dm[0]) / len0, (d0[1] - dm[1]) / len0];
                let gap = (g1[0] - g0[0]).hypot(g1[1] - g0[1]);
                let size = g1[0].hypot(g1[1]).max(g0[0].hypot(g0[1]));
                if gap > tolerance * size {
                    return u;
                }
                let g = g1;
                Box::new(move |p: [f64; 2]| {
                    let sproj = (p[0] - p1[0]) * t[0] + (p[1] - p1[1]) * t[1];
                    [d1[0] + g[0] * sproj, d1[1] + g[1] * sproj]
                })
            }
            Model::Limited { cap: capped, .. } => {
                let g1 = [(d1[0] - d0[0]) / len, (d1[1] - d0[1]) / len];
                if h.len() < 3 {
                    return u;
                }
                let (pm, dm) = h[h.len() - 3];
                let len0 = (p0[0] - pm[0]).hypot(p0[1] - pm[1]);
                if len0 < 1e-9 {
                    return u;
                }
                let g0 = [(d0[0] - dm[0]) / len0, (d0[1] - dm[1]) / len0];
                let minmod = |a: f64, b: f64| {
                    if a * b > 0.0 {
                        a.signum() * a.abs().min(b.abs())
                    } else {
                        0.0
                    }
                };
                let g = [minmod(g1[0], g0[0]), minmod(g1[1], g0[1])];
                Box::new(move |p: [f64; 2]| {
                    let sproj = (p[0] - p1[0]) * t[0] + (p[1] - p1[1]) * t[1];
                    let f = [d1[0] + g[0] * sproj, d1[1] + g[1] * sproj];
                    let m = f[0].hypot(f[1]);
                    if capped && m > cap {
                        [f[0] * cap / m, f[1] * cap / m]
                    } else {
                        f
                    }
                })
            }
            Model::Linear { cap: capped, .. } => {
                let g = [(d1[0] - d0[0]) / len, (d1[1] - d0[1]) / len];
                Box::new(move |p: [f64; 2]| {
                    let sproj = (p[0] - p1[0]) * t[0] + (p[1] - p1[1]) * t[1];
                    let mut f = [d1[0] + g[0] * sproj, d1[1] + g[1] * sproj];
                    let m = f[0].hypot(f[1]);
                    if capped && m > cap {
                        f = [f[0] * cap / m, f[1] * cap / m];
                    }
                    f
                })
            }
            Model::Rotating { .. } => {
                let a0 = d0[1].atan2(d0[0]);
                let a1 = d1[1].atan2(d1[0]);
                let mut da = a1 - a0;
                while da > std::f64::consts::PI {
                    da -= 2.0 * std::f64::consts::PI;
                }
                while da < -std::f64::consts::PI {
                    da += 2.0 * std::f64::consts::PI;
                }
                let omega = da / len;
                let m1 = d1[0].hypot(d1[1]);
                let m0 = d0[0].hypot(d0[1]);
                let kappa = if m0 > 1e-12 && m1 > 1e-12 {
                    (m1 / m0).ln() / len
                } else {
                    0.0
                };
                Box::new(move |p: [f64; 2]| {
                    let sproj = (p[0] - p1[0]) * t[0] + (p[1] - p1[1]) * t[1];
                    let m = (m1 * (kappa * sproj).exp()).min(cap);
                    let a = a1 + omega * sproj;
                    [m * a.cos(), m * a.sin()]
                })
            }
        };
        let iterations = match self.model {
            Model::Linear { iterations, .. }
            | Model::Rotating { iterations }
            | Model::Limited { iterations, .. } => iterations,
            Model::Consistent { .. } => 1,
            Model::Uniform | Model::Temporal { .. } => 0,
        };
        let mut n = n;
        let q = 1.0 - self.vehicle.friction * self.vehicle.dt;
        let dt = self.vehicle.dt;
        for _ in 0..iterations {
            if n == usize::MAX {
                break;
            }
            // Simulate the plan's path under the model with heading u, the
            // weighted mean field felt (weights: effect on p at step n+1).
            let steps = n + 1;
            let mut st = *s;
            let (mut sx, mut sy, mut w) = (0.0, 0.0, 0.0);
            for k in 0..steps {
                let f = field([st.x, st.y]);
                // Effect of d_k on p_steps: dt * beta_{steps-k-1}.
                let m = steps - k - 1;
                let beta = if m == 0 {
                    0.0
                } else {
                    dt * (1.0 - q.powi(m as i32)) / (1.0 - q)
                };
                let weight = dt * beta;
                sx += weight * f[0];
                sy += weight * f[1];
                w += weight;
                st = self.vehicle.step(&st, u, f);
            }
            if w <= 0.0 {
                break;
            }
            let dbar = [sx / w, sy / w];
            let (n2, u2) = plan(s, dbar, &self.coef, self.r);
            n = n2;
            u = u2;
        }
        u
    }
}

impl Policy for Controller {
    fn act(&mut self, observations: &[f64], obs_dim: usize, actions: &mut [f64]) {
        assert_eq!(observations.len(), obs_dim);
        let s = State::from_array([
            observations[0],
            observations[1],
            observations[2],
            observations[3],
        ]);
        // The newest measured disturbance (zero before the first step), as
        // the estimate memory would hold it.
        let [newest, _, _] = dynamics::measurements(&s, &observations[4..], &self.vehicle);
        let u = self.heading(&s, newest.map_or([0.0, 0.0], |m| m.disturbance));
        actions.copy_from_slice(&u);
    }
}

/// Makes a fresh controller for an episode.
type MakePolicy = Box<dyn Fn() -> Box<dyn Policy>>;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let suite = Suite::from_file(args[0].as_ref())?;
    let base = EnvConfig::default();
    // The alternatives measure as the library's controller along the path.
    let env = Intercept::along_path(&base).env(&base);
    let starts = suite.starts(&env);
    let cache = std::env::temp_dir().join(format!("field_model-{}.oracle", suite.name));
    let oracle: Vec<f64> = match std::fs::read_to_string(&cache) {
        Ok(text) => text.lines().map(|l| l.parse().unwrap()).collect(),
        Err(_) => {
            let o = oracle_suite(
                &suite,
                &EnvConfig::default(),
                &OracleOptions::default(),
                2,
                None,
            )?;
            let v: Vec<f64> = o
                .iter()
                .map(|o| mean_length(o.lengths.iter().copied()))
                .collect();
            std::fs::write(
                &cache,
                v.iter().map(|x| format!("{x}\n")).collect::<String>(),
            )
            .unwrap();
            v
        }
    };
    let vehicle = Vehicle {
        dt: env.dt,
        friction: env.friction,
    };
    let coef = coefficients(&vehicle, dynamics::intercept_horizon(env.max_episode_steps));
    // The library's controllers, each under the environment it reads, then
    // the alternatives; every episode with a controller of its own.
    let mut entries: Vec<(String, EnvConfig, MakePolicy)> = Vec::new();
    for (name, controller) in [
        ("intercept_heading", Intercept::new(&base)),
        ("intercept_heading_along_path", Intercept::along_path(&base)),
    ] {
        entries.push((
            name.into(),
            controller.env(&base),
            Box::new(move || Box::new(controller)),
        ));
    }
    let models: Vec<(&str, Model)> = vec![
        (
            "along the path, slopes tested at 0.5, replanned once",
            Model::Consistent { tolerance: 0.5 },
        ),
        (
            "along the path, slopes tested at 0.25, replanned once",
            Model::Consistent { tolerance: 0.25 },
        ),
        (
            "along the path, slopes tested at 0.1, replanned once",
            Model::Consistent { tolerance: 0.1 },
        ),
        (
            "along the path, slope limited, replanned once",
            Model::Limited {
                iterations: 1,
                cap: false,
            },
        ),
        (
            "along the path, slope limited, capped, replanned once",
            Model::Limited {
                iterations: 1,
                cap: true,
            },
        ),
        ("uniform, one episode at a time", Model::Uniform),
        (
            "along the path, untested, replanned once",
            Model::Linear {
                iterations: 1,
                cap: false,
            },
        ),
        (
            "along the path, untested, replanned 3 times",
            Model::Linear {
                iterations: 3,
                cap: false,
            },
        ),
        (
            "along the path, untested, replanned 6 times",
            Model::Linear {
                iterations: 6,
                cap: false,
            },
        ),
        (
            "along the path, capped, replanned once",
            Model::Linear {
                iterations: 1,
                cap: true,
            },
        ),
        (
            "along the path, capped, replanned 3 times",
            Model::Linear {
                iterations: 3,
                cap: true,
            },
        ),
        (
            "turning along the path, replanned once",
            Model::Rotating { iterations: 1 },
        ),
        (
            "turning along the path, replanned 3 times",
            Model::Rotating { iterations: 3 },
        ),
        (
            "continued in time, replanned once",
            Model::Temporal { iterations: 1 },
        ),
        (
            "continued in time, replanned 3 times",
            Model::Temporal { iterations: 3 },
        ),
    ];
    for (name, model) in models {
        let coef = coef.clone();
        let make = move || -> Box<dyn Policy> {
            Box::new(Controller {
                vehicle,
                r: base.goal_radius,
                coef: coef.clone(),
                model,
                history: Vec::new(),
                last_position: None,
            })
        };
        entries.push((name.into(), env.clone(), Box::new(make)));
    }
    let attacked = std::env::var("ATTACK").is_ok();
    for (name, config, make) in &entries {
        // Each episode from its start alone, under `disturber` if given.
        let episode = |start: &State, config: &EnvConfig, i: usize| -> Result<_, String> {
            let mut policy = make();
            let starts = std::slice::from_ref(start);
            let episodes = if attacked {
                // Pushes of 0.5 in a direction drawn every step instead of
                // the field, each start's from a seed of its own.
                let mut push = experiments::RandomPush {
                    budget: 0.5,
                    rng: rand_chacha::ChaCha8Rng::seed_from_u64(i as u64),
                };
                experiments::evaluate_disturbed(
                    policy.as_mut(),
                    &mut push,
                    starts,
                    config,
                    PAPER_GAMMA,
                )
            } else {
                evaluate(policy.as_mut(), starts, config, PAPER_GAMMA)
            };
            let episode = episodes.map_err(|e| e.to_string())?;
            Ok((episode[0].length, episode[0].discounted_return))
        };
        if attacked {
            let mut total = 0.0;
            for (i, start) in starts.iter().enumerate() {
                total += episode(start, config, i)?.1;
            }
            println!("{name}: random pushes {:.2}", total / starts.len() as f64);
            continue;
        }
        let mut behind = Vec::new();
        for (field, oracle) in suite.fields.iter().zip(&oracle) {
            let config = config.under(field.disturbance.clone());
            let mut lengths = Vec::new();
            for (i, start) in starts.iter().enumerate() {
                lengths.push(episode(start, &config, i)?.0);
            }
            behind.push((
                field.name.clone(),
                mean_length(lengths.into_iter()) - oracle,
            ));
        }
        report(name, &behind);
    }
    Ok(())
}

/// Prints the mean steps behind the oracle, the fields within 2 steps and
/// the worst field.
fn report(name: &str, behind: &[(String, f64)]) {
    let within = behind.iter().filter(|(_, b)| *b <= 2.0).count();
    let (worst, most) = behind.iter().fold(
        ("", f64::MIN),
        |w, (n, b)| if *b > w.1 { (n, *b) } else { w },
    );
    let mean = behind.iter().map(|(_, b)| b).sum::<f64>() / behind.len() as f64;
    println!(
        "{name}: {mean:+.2} steps behind the oracle, within 2 steps on {within} of {} fields, worst {worst} ({most:+.2})",
        behind.len()
    );
}
