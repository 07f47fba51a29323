//! A diagnostic: how large a residual agent's actions are. Under a prior
//! the heading flown is the controller's plus `residual_scale` times the
//! action, which (without `clip_residual`) nothing bounds; this prints, per
//! field of a suite, the mean and largest length of the agent's mean
//! actions over the suite's starts and the share of steps with a component
//! beyond `[-1, 1]`, and the correction those make (the scale times the
//! mean length).
//!
//! ```sh
//! cargo run --release -p experiments --example residual_size -- runs/ablation/rarl_angle_swirl_blind_sixteenth-seed0 configs/heldout.toml swirl-8 current_v-2
//! ```
//!
//! With no field named, every field of the suite.

use experiments::{ActionMode, AgentPolicy, PAPER_GAMMA, Suite, evaluate, load_agent};

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    let [_, run, suite, fields @ ..] = args.as_slice() else {
        return Err("usage: residual_size RUN_DIR SUITE.toml [FIELD ...]".into());
    };
    let saved = load_agent(run.as_ref())?;
    let suite = Suite::from_file(suite.as_ref())?;
    let starts = suite.starts(&saved.env);
    let scale = saved.env.residual_scale;
    for field in &suite.fields {
        if !fields.is_empty() && !fields.contains(&field.name) {
            continue;
        }
        let config = saved.env.under(field.disturbance.clone());
        let mut policy = AgentPolicy::new(&saved.agent, ActionMode::Deterministic);
        let episodes = evaluate(&mut policy, &starts, &config, PAPER_GAMMA)
            .map_err(|e| format!("{}: {e}", field.name))?;
        let (mut steps, mut total, mut largest, mut beyond) = (0usize, 0.0, 0.0f64, 0usize);
        for action in episodes.iter().flat_map(|e| &e.actions) {
            let length = action[0].hypot(action[1]);
            steps += 1;
            total += length;
            largest = largest.max(length);
            beyond += usize::from(action[0].abs() > 1.0 || action[1].abs() > 1.0);
        }
        let mean = total / steps as f64;
        println!(
            "{}: mean |a| {mean:.3} (the correction {:.3}), largest {largest:.3}, a component beyond [-1, 1] in {:.1} % of the steps",
            field.name,
            scale * mean,
            100.0 * beyond as f64 / steps as f64
        );
    }
    Ok(())
}
