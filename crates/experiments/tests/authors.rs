//! Importing the authors' released networks: files in PyTorch's legacy
//! `torch.save` format and the authors' test records, written here by a
//! small writer of the same opcodes, read back as our agents.

#[path = "../../test_support/temp_dir.rs"]
mod temp_dir;
use temp_dir::TempDir;

use std::path::Path;

use experiments::{
    AUTHORS_SEEDS, AuthorsMethod, EvalSummary, ImportedAgent, Method, Profile, SweepPaths,
    agent_from_state_dict, compare_with_stored, evaluate_agent_episodes, jobs, load_agent,
    load_checkpoint, paper_test_starts, read_state_dict, read_stored_test, render_results,
    run_sweep,
};

/// A fresh, empty folder of this test process, named `name`: removed when
/// the test passes.
fn temp_dir(name: &str) -> TempDir {
    TempDir::new(&format!("authors-{name}"))
}

/// Pickle opcodes, as CPython's protocol 2 writes them.
#[derive(Default)]
struct Pickle(Vec<u8>);

impl Pickle {
    fn op(&mut self, bytes: &[u8]) -> &mut Self {
        self.0.extend_from_slice(bytes);
        self
    }
    fn proto(&mut self) -> &mut Self {
        self.op(&[0x80, 2])
    }
    fn str(&mut self, s: &str) -> &mut Self {
        self.op(b"X")
            .op(&(s.len() as u32).to_le_bytes())
            .op(s.as_bytes())
    }
    fn int(&mut self, v: i32) -> &mut Self {
        self.op(b"J").op(&v.to_le_bytes())
    }
    /// A non-negative integer of up to 64 bits (LONG1: little-endian
    /// two's complement, a zero byte added where the top bit is set).
    fn long(&mut self, v: u64) -> &mut Self {
        let mut digits = v.to_le_bytes().to_vec();
        while digits.len() > 1
            && digits[digits.len() - 1] == 0
            && digits[digits.len() - 2] & 0x80 == 0
        {
            digits.pop();
        }
        if digits[digits.len() - 1] & 0x80 != 0 {
            digits.push(0);
        }
        self.op(&[0x8a, digits.len() as u8]);
        self.op(&digits)
    }

    fn float(&mut self, v: f64) -> &mut Self {
        self.op(b"G").op(&v.to_be_bytes())
    }
    fn global(&mut self, module: &str, name: &str) -> &mut Self {
        self.op(b"c")
            .op(module.as_bytes())
            .op(b"\n")
            .op(name.as_bytes())
            .op(b"\n")
    }
    fn stop(&mut self) -> &mut Self {
        self.op(b".")
    }
}

/// A tensor to write: name, shape, row-major values.
type Spec = (String, Vec<usize>, Vec<f32>);

/// `torch.save(state_dict, path)` in the legacy format: the magic number,
/// the protocol version, the system info, the dict (each tensor a
/// `_rebuild_tensor_v2` of a persistent storage), the storage keys, and the
/// storages' bytes.
fn torch_save(path: &Path, tensors: &[Spec]) {
    torch_save_views(path, tensors, None);
}

/// A view a file claims for its tensors (offset, shape, stride) and the
/// element count its storages' headers claim, whatever they hold.
struct Claimed {
    offset: u64,
    shape: Vec<u64>,
    stride: Vec<u64>,
    count: u64,
}

/// [`torch_save`], with every tensor's view and storage header replaced by
/// `claimed` if given (a crafted or damaged file).
fn torch_save_views(path: &Path, tensors: &[Spec], claimed: Option<&Claimed>) {
    let mut p = Pickle::default();
    p.proto()
        .op(&[0x8a, 10])
        .op(&0x1950a86a20f9469cfc6c_u128.to_le_bytes()[..10])
        .stop();
    p.proto().op(b"M").op(&1001_u16.to_le_bytes()).stop();
    p.proto()
        .op(b"}(")
        .str("protocol_version")
        .op(b"M")
        .op(&1001_u16.to_le_bytes())
        .str("little_endian")
        .op(&[0x88])
        .op(b"u")
        .stop();
    p.proto()
        .global("collections", "OrderedDict")
        .op(b")Rq\x01(");
    for (k, (name, shape, data)) in tensors.iter().enumerate() {
        p.str(name)
            .global("torch._utils", "_rebuild_tensor_v2")
            .op(b"((");
        p.str("storage")
            .global("torch", "FloatStorage")
            .str(&format!("{}", 1000 + k))
            .str("cpu")
            .int(data.len() as i32)
            .op(b"Nt")
            .op(b"Q");
        let mut stride = 1;
        let mut strides = vec![0; shape.len()];
        for d in (0..shape.len()).rev() {
            strides[d] = stride as u64;
            stride *= shape[d];
        }
        let shape: Vec<u64> = shape.iter().map(|&n| n as u64).collect();
        let (offset, shape, strides) = match claimed {
            Some(c) => (c.offset, c.shape.clone(), c.stride.clone()),
            None => (0, shape, strides),
        };
        p.long(offset).op(b"(");
        for n in shape {
            p.long(n);
        }
        p.op(b"t(");
        for s in strides {
            p.long(s);
        }
        p.op(b"t")
            .op(&[0x89])
            .global("collections", "OrderedDict")
            .op(b")R")
            .op(b"tR");
    }
    p.op(b"u").stop();
    p.proto().op(b"](");
    for k in 0..tensors.len() {
        p.str(&format!("{}", 1000 + k));
    }
    p.op(b"e").stop();
    for (_, _, data) in tensors {
        let count = claimed.map_or(data.len() as u64, |c| c.count);
        p.op(&count.to_le_bytes());
        for v in data {
            p.op(&v.to_le_bytes());
        }
    }
    std::fs::write(path, &p.0).unwrap();
}

/// The authors' `MLPActorCritic` state dict for `obs` inputs and hidden
/// widths `hidden`, with values from a simple deterministic sequence.
fn actor_critic(obs: usize, hidden: &[usize], salt: f32) -> Vec<Spec> {
    let mut counter = 0_u32;
    let mut next = |n: usize| -> Vec<f32> {
        (0..n)
            .map(|_| {
                counter += 1;
                ((counter as f32 * 0.7548 + salt).sin()) * 0.5
            })
            .collect()
    };
    let mut specs = vec![("pi.log_std".to_owned(), vec![2], next(2))];
    for (prefix, out) in [("pi.mu_net", 2), ("v.v_net", 1)] {
        let mut widths = vec![obs];
        widths.extend_from_slice(hidden);
        widths.push(out);
        for (k, pair) in widths.windows(2).enumerate() {
            let (i, o) = (pair[0], pair[1]);
            specs.push((
                format!("{prefix}.{}.weight", 2 * k),
                vec![o, i],
                next(o * i),
            ));
            specs.push((format!("{prefix}.{}.bias", 2 * k), vec![o], next(o)));
        }
    }
    specs
}

fn get<'a>(specs: &'a [Spec], name: &str) -> &'a [f32] {
    &specs.iter().find(|(n, _, _)| n == name).unwrap().2
}

#[test]
fn a_legacy_state_dict_reads_back_as_written() {
    let dir = temp_dir("read");
    let specs = actor_critic(4, &[3], 0.1);
    let path = dir.join("nn_data_pposwirl_0");
    torch_save(&path, &specs);
    let read = read_state_dict(&path).unwrap();
    assert_eq!(read.len(), specs.len());
    for ((name, tensor), (n, shape, data)) in read.iter().zip(&specs) {
        assert_eq!(name, n);
        assert_eq!(&tensor.shape, shape);
        assert_eq!(&tensor.data, data);
    }
}

#[test]
fn the_imported_network_computes_the_authors_forward_pass() {
    let specs = actor_critic(4, &[3, 5], 0.3);
    let dir = temp_dir("forward");
    let path = dir.join("net");
    torch_save(&path, &specs);
    let agent = agent_from_state_dict(&read_state_dict(&path).unwrap(), 4).unwrap();
    // PyTorch's Linear: y = x Wᵀ + b with W (out, in), row-major.
    let linear = |x: &[f32], w: &[f32], b: &[f32]| -> Vec<f32> {
        let out = b.len();
        (0..out)
            .map(|o| {
                b[o] + x
                    .iter()
                    .enumerate()
                    .map(|(i, v)| v * w[o * x.len() + i])
                    .sum::<f32>()
            })
            .collect()
    };
    let obs = [0.3_f32, -1.2, 0.05, 0.4];
    let mut h = obs.to_vec();
    for k in [0, 2] {
        h = linear(
            &h,
            get(&specs, &format!("pi.mu_net.{k}.weight")),
            get(&specs, &format!("pi.mu_net.{k}.bias")),
        )
        .into_iter()
        .map(f32::tanh)
        .collect();
    }
    let mean = linear(
        &h,
        get(&specs, "pi.mu_net.4.weight"),
        get(&specs, "pi.mu_net.4.bias"),
    );
    let ours = agent.mean_action(&agent.input(&obs)).to_row_major();
    assert_eq!(ours.len(), mean.len());
    for (a, b) in ours.iter().zip(&mean) {
        assert!((a - b).abs() < 1e-6, "ours {ours:?}, PyTorch's {mean:?}");
    }
    assert_eq!(
        agent.pi_params.value(agent.log_std).to_row_major(),
        get(&specs, "pi.log_std")
    );
}

#[test]
fn files_that_are_not_such_state_dicts_are_refused_with_the_reason() {
    let dir = temp_dir("bad");
    let check = |name: &str, bytes: &[u8], expected: &str| {
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        let err = read_state_dict(&path).unwrap_err().to_string();
        assert!(err.contains(name), "{err}");
        assert!(err.contains(expected), "{name}: {err}");
    };
    check("zip", b"PK\x03\x04rest", "zip archive");
    check("text", b"hello", "not a legacy torch.save file");
    check("pickle", b"\x80\x02K\x05.", "not torch's magic number");
    // A real file cut short, and one with bytes after it.
    let specs = actor_critic(4, &[3], 0.2);
    let whole = dir.join("whole");
    torch_save(&whole, &specs);
    let bytes = std::fs::read(&whole).unwrap();
    check("cut", &bytes[..bytes.len() - 3], "does not fit");
    let mut longer = bytes.clone();
    longer.extend_from_slice(b"xyz");
    check("longer", &longer, "3 bytes follow the last storage");
    assert!(
        read_state_dict(&dir.join("absent"))
            .unwrap_err()
            .to_string()
            .contains("cannot read")
    );
}

#[test]
fn views_and_storages_whose_numbers_do_not_fit_are_refused_not_a_crash() {
    // Offsets, shapes, strides and element counts are the file's numbers:
    // products and sums that overflow, and views far larger than their
    // storage, are refused before anything is allocated for them.
    let dir = temp_dir("crafted");
    let tensor: Vec<Spec> = vec![("pi.0.weight".into(), vec![2, 2], vec![0.5; 4])];
    let cases = [
        (
            "bigshape",
            0,
            vec![1 << 40, 1],
            vec![1, 1],
            4,
            "reaches past its storage of 4",
        ),
        (
            "wrapshape",
            0,
            vec![1 << 32, 1 << 32],
            vec![1, 1],
            4,
            "reaches past its storage",
        ),
        (
            "hugeshape",
            0,
            vec![1 << 62, 4],
            vec![1, 1],
            4,
            "reaches past its storage",
        ),
        (
            "hugestride",
            0,
            vec![2, 2],
            vec![1 << 63, 1 << 63],
            4,
            "reaches past its storage",
        ),
        (
            "hugeoffset",
            u64::MAX,
            vec![2],
            vec![1],
            4,
            "reaches past its storage",
        ),
        (
            "repeats",
            0,
            vec![1 << 40],
            vec![0],
            4,
            "more than its storage of 4",
        ),
        (
            "hugecount",
            0,
            vec![2, 2],
            vec![2, 1],
            (1 << 62) - 1,
            "does not fit",
        ),
        (
            "maxcount",
            0,
            vec![2, 2],
            vec![2, 1],
            u64::MAX,
            "does not fit",
        ),
    ];
    for (name, offset, shape, stride, count, expected) in cases {
        let path = dir.join(name);
        let claimed = Claimed {
            offset,
            shape,
            stride,
            count,
        };
        torch_save_views(&path, &tensor, Some(&claimed));
        let err = read_state_dict(&path).unwrap_err().to_string();
        assert!(
            err.contains(name) && err.contains(expected),
            "{name}: {err}"
        );
    }
    // The same writer with the honest view reads back.
    let path = dir.join("honest");
    let honest = Claimed {
        offset: 0,
        shape: vec![2, 2],
        stride: vec![2, 1],
        count: 4,
    };
    torch_save_views(&path, &tensor, Some(&honest));
    let read = read_state_dict(&path).unwrap();
    assert_eq!(read.len(), 1, "{read:?}");
}

#[test]
fn networks_of_other_shapes_are_refused_naming_the_tensor() {
    let tensors = |specs: &[Spec]| {
        let dir = temp_dir("shapes");
        let path = dir.join("net");
        torch_save(&path, specs);
        read_state_dict(&path).unwrap()
    };
    // Eight inputs where the environment gives four.
    let err = agent_from_state_dict(&tensors(&actor_critic(8, &[3], 0.0)), 4).unwrap_err();
    assert!(
        err.contains("pi.mu_net.0.weight") && err.contains("4 inputs"),
        "{err}"
    );
    // A bias of the wrong length.
    let mut specs = actor_critic(4, &[3], 0.0);
    specs[2] = ("pi.mu_net.0.bias".into(), vec![2], vec![0.0; 2]);
    let err = agent_from_state_dict(&tensors(&specs), 4).unwrap_err();
    assert!(err.contains("pi.mu_net.0.bias"), "{err}");
    // No log-std; a stray tensor.
    let mut specs = actor_critic(4, &[3], 0.0);
    specs.remove(0);
    let err = agent_from_state_dict(&tensors(&specs), 4).unwrap_err();
    assert!(err.contains("pi.log_std"), "{err}");
    let mut specs = actor_critic(4, &[3], 0.0);
    specs.push(("extra.weight".into(), vec![1], vec![1.0]));
    let err = agent_from_state_dict(&tensors(&specs), 4).unwrap_err();
    assert!(err.contains("extra.weight"), "{err}");
    // Values that are not finite.
    let mut specs = actor_critic(4, &[3], 0.0);
    specs[1].2[0] = f32::NAN;
    let err = agent_from_state_dict(&tensors(&specs), 4).unwrap_err();
    assert!(err.contains("not finite"), "{err}");
}

/// A `res/` folder with every released network of the methods, for the
/// paper's fields (small networks of the authors' layout).
fn fake_res(dir: &Path) {
    for seed in AUTHORS_SEEDS {
        for (k, field) in ["swirl", "current_v", "current_h", "const"]
            .iter()
            .enumerate()
        {
            torch_save(
                &dir.join(format!("nn_data_ppo{field}_{seed}")),
                &actor_critic(4, &[6], seed as f32 + k as f32),
            );
        }
        torch_save(
            &dir.join(format!("nn_data_ppo_adv_single_{seed}_pro")),
            &actor_critic(4, &[6], 10.0 + seed as f32),
        );
        torch_save(
            &dir.join(format!("nn_data_ppo_adv_double_{seed}_pro")),
            &actor_critic(8, &[6], 20.0 + seed as f32),
        );
    }
}

#[test]
fn an_imported_agent_saves_and_loads_where_checkpoints_do() {
    let dir = temp_dir("imported");
    fake_res(&dir);
    let env = dynamics::EnvConfig::default();
    let imported = ImportedAgent::read(&dir, AuthorsMethod::RobustMemory, 3, None, &env).unwrap();
    assert_eq!(imported.env.obs_dim(), 8);
    assert_eq!(imported.agent.obs_dim, 8);
    let path = dir.join("agent.json");
    imported.save(&path).unwrap();
    assert_eq!(ImportedAgent::load(&path).unwrap(), imported);
    let loaded = load_agent(&path).unwrap();
    assert_eq!(loaded.agent, imported.agent);
    assert_eq!(loaded.env, imported.env);
    // An agent that cannot fly the vehicle is refused as a checkpoint is:
    // one acting in 3 dimensions, one whose samples would overflow.
    let mut wide = imported.clone();
    wide.agent = ppo::ActorCritic::new(
        8,
        3,
        &[4],
        -0.5,
        false,
        &mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0),
    );
    wide.save(&path).unwrap();
    let err = ImportedAgent::load(&path).unwrap_err().to_string();
    assert!(err.contains("acts in 3 dimensions"), "{err}");
    let mut diverged = imported.clone();
    let log_std = diverged.agent.log_std;
    diverged.agent.pi_params.value_mut(log_std).as_mut_slice()[0] = 100.0;
    diverged.save(&path).unwrap();
    let err = ImportedAgent::load(&path).unwrap_err().to_string();
    assert!(err.contains("log-std 100 is past 20"), "{err}");
    imported.save(&path).unwrap();
    // It evaluates but does not train: resuming it is refused, saying so.
    let err = load_checkpoint(&path).err().unwrap();
    assert!(err.contains("imported agent"), "{err}");
    // PPO needs its field, one of the paper's.
    let err = ImportedAgent::read(&dir, AuthorsMethod::Ppo, 0, Some("swirl-2"), &env).unwrap_err();
    assert!(err.contains("swirl-2"), "{err}");
    let err = ImportedAgent::read(&dir, AuthorsMethod::Ppo, 0, None, &env).unwrap_err();
    assert!(err.contains("field"), "{err}");
    // A file that is missing is named.
    let err =
        ImportedAgent::read(&dir.join("none"), AuthorsMethod::Robust, 0, None, &env).unwrap_err();
    assert!(err.contains("nn_data_ppo_adv_single_0_pro"), "{err}");
}

#[test]
fn the_authors_test_records_read_their_returns() {
    // pickle.dump({'test': [{'episode_reward': -3, 'episode_reward_disc':
    // -2.9997, 'episode_timestaps': 3}, ...]}), protocol 2.
    let mut p = Pickle::default();
    p.proto().op(b"}(").str("test").op(b"](");
    for (reward, disc, steps) in [(-3, -2.9997, 3), (-101, -100.49666, 101)] {
        p.op(b"}(")
            .str("episode_reward")
            .int(reward)
            .str("episode_reward_disc")
            .float(disc)
            .str("episode_timestaps")
            .int(steps)
            .op(b"u");
    }
    p.op(b"e").op(b"u").stop();
    let dir = temp_dir("records");
    let path = dir.join("data_test_ppo_0_swirl.pickle");
    std::fs::write(&path, &p.0).unwrap();
    let episodes = read_stored_test(&path).unwrap();
    assert_eq!(episodes.len(), 2);
    assert_eq!(episodes[1].reward, -101.0);
    assert_eq!(episodes[1].discounted, -100.49666);
    assert_eq!(episodes[0].steps, 3);
    assert_eq!(episodes[0].start, None);
    let other = dir.join("other.pickle");
    std::fs::write(&other, b"\x80\x02}.").unwrap();
    let err = read_stored_test(&other).unwrap_err();
    assert!(
        err.contains("other.pickle") && err.contains("`test`"),
        "{err}"
    );
}

/// The authors' test record of `episodes` (undiscounted return, discounted
/// return, steps, start), each start stored as the first of its `states`, a
/// float64 NumPy array as `pickle.dump` (protocol 2) writes one.
fn stored_test(episodes: &[(f64, f64, u32, [f64; 4])]) -> Vec<u8> {
    let mut p = Pickle::default();
    p.proto().op(b"}(").str("test").op(b"](");
    for &(reward, disc, steps, start) in episodes {
        p.op(b"}(")
            .str("episode_reward")
            .float(reward)
            .str("episode_reward_disc")
            .float(disc)
            .str("episode_timestaps")
            .int(steps as i32)
            .str("states")
            .op(b"](");
        // numpy.core.multiarray._reconstruct(numpy.ndarray, (0,), b'b'),
        // then its state (1, (4,), dtype('f8'), False, data).
        p.global("numpy.core.multiarray", "_reconstruct")
            .global("numpy", "ndarray")
            .int(0)
            .op(b"\x85")
            .op(b"C\x01b")
            .op(b"\x87R")
            .op(b"(")
            .int(1)
            .int(4)
            .op(b"\x85");
        p.global("numpy", "dtype")
            .str("f8")
            .int(0)
            .int(1)
            .op(b"\x87R")
            .op(b"(")
            .int(3)
            .str("<")
            .op(b"NNN")
            .int(-1)
            .int(-1)
            .int(0)
            .op(b"tb");
        let data: Vec<u8> = start.iter().flat_map(|v| v.to_le_bytes()).collect();
        p.op(&[0x89, b'C', data.len() as u8]).op(&data).op(b"tb");
        p.op(b"e").op(b"u");
    }
    p.op(b"e").op(b"u").stop();
    p.0
}

#[test]
fn a_comparison_with_the_stored_test_counts_the_same_starts_and_the_spread() {
    let dir = temp_dir("stored");
    fake_res(&dir);
    let env = dynamics::EnvConfig::default();
    let imported = ImportedAgent::read(&dir, AuthorsMethod::Ppo, 0, Some("swirl"), &env).unwrap();
    let starts = paper_test_starts();
    // Their returns: made up, known; 7 of their starts 1e-6 m off ours.
    let episodes: Vec<(f64, f64, u32, [f64; 4])> = starts
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let off = if i % 14 == 3 { 1e-6 } else { 0.0 };
            let steps = 40 + (i as u32 * 7) % 61;
            let disc = -(steps as f64) + 0.01 * i as f64;
            (-(steps as f64), disc, steps, [s.x + off, s.y, s.vx, s.vy])
        })
        .collect();
    let path = dir.join("data_test_ppo_0_swirl.pickle");
    std::fs::write(&path, stored_test(&episodes)).unwrap();
    let stored = read_stored_test(&path).unwrap();
    assert_eq!(stored[5].start, Some(episodes[5].3));
    let c = compare_with_stored(&dir, &imported, "swirl", &starts).unwrap();
    assert_eq!(c.same_starts, (93, 100));
    // Theirs: the mean and population std of the stored returns.
    let n = episodes.len() as f64;
    let mean = episodes.iter().map(|e| e.1).sum::<f64>() / n;
    let std = (episodes.iter().map(|e| (e.1 - mean).powi(2)).sum::<f64>() / n).sqrt();
    assert!(
        (c.theirs.mean - mean).abs() < 1e-12,
        "{} vs {mean}",
        c.theirs.mean
    );
    assert!(
        (c.theirs.std - std).abs() < 1e-12,
        "{} vs {std}",
        c.theirs.std
    );
    let undiscounted = episodes.iter().map(|e| e.0).sum::<f64>() / n;
    assert!((c.theirs_undiscounted.mean - undiscounted).abs() < 1e-12);
    // Ours: the agent's own evaluation under the swirl, sampled and mean.
    let under = imported
        .env
        .under(disturbances::Field::named("swirl").unwrap());
    let ours = |stochastic| {
        let episodes = evaluate_agent_episodes(&imported.agent, &starts, &under, stochastic);
        EvalSummary::of(&episodes.unwrap()).discounted
    };
    let (sampled, deterministic) = (ours(true), ours(false));
    assert_eq!(c.ours, sampled);
    assert_eq!(c.ours_mean_actions, deterministic);
    assert_ne!(sampled, deterministic);
    let z = (sampled.mean - mean) / (sampled.std.powi(2) / n + std.powi(2) / n).sqrt();
    assert!((c.z - z).abs() < 1e-9, "{} vs {z}", c.z);
    // A record of another length is refused, naming it.
    std::fs::write(&path, stored_test(&episodes[..99])).unwrap();
    let err = compare_with_stored(&dir, &imported, "swirl", &starts).unwrap_err();
    assert!(
        err.contains("data_test_ppo_0_swirl.pickle") && err.contains("99 episodes"),
        "{err}"
    );
}

#[test]
fn reproduce_with_the_authors_adds_their_seeds_as_rows() {
    let root = temp_dir("sweep");
    let res = root.join("res");
    std::fs::create_dir_all(&res).unwrap();
    fake_res(&res);
    let mut profile: Profile = toml::from_str(
        r#"
name = "authors-test"
seeds = [0]
disturbances = ["swirl"]
methods = ["baseline"]
checkpoint_every = 10
figure_starts = 2
[validation]
count = 5
seed = 7
[ppo]
iterations = 1
"#,
    )
    .unwrap();
    profile.add_authors();
    profile.validate().unwrap();
    assert_eq!(
        profile.methods.iter().map(Method::name).collect::<Vec<_>>(),
        [
            "authors_ppo",
            "authors_robust_memory",
            "authors_robust",
            "baseline"
        ]
    );
    // 10 seeds each: PPO on its one field, the robust methods.
    assert_eq!(jobs(&profile).len(), 31);
    let mut paths = SweepPaths::new(&root, &profile);
    // Without the files the jobs say what they need.
    let failures = run_sweep(&paths, &profile, &jobs(&profile), 1, false, true).unwrap();
    assert_eq!(failures.len(), 30);
    assert!(failures[0].1.contains("--authors"), "{}", failures[0].1);
    paths.authors = Some(res.clone());
    let failures = run_sweep(&paths, &profile, &jobs(&profile), 2, false, true).unwrap();
    assert!(failures.is_empty(), "{failures:?}");
    let results: Vec<_> = jobs(&profile)
        .iter()
        .map(|job| {
            experiments::read_job_result(&paths, &profile, job)
                .unwrap()
                .unwrap()
        })
        .collect();
    let files = render_results(&profile, &results).unwrap();
    let readme = &files[0].1;
    assert!(
        readme.contains("Authors' PPO (released agents)"),
        "{readme}"
    );
    assert!(readme.contains("(seed "), "{readme}");
    // The stored result names its source file.
    let one = &results[0];
    assert_eq!(one.imported.as_ref().unwrap().source, "nn_data_pposwirl_0");
    // The authors' PPO is for the paper's fields only.
    let mut other: Profile = profile.clone();
    other.disturbances = vec!["zero".into()];
    let err = other.validate();
    assert!(err.is_err_and(|e| e.contains("authors_ppo")));
}
