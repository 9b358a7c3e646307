//! Writes what `scripts/sb3_crosscheck/` compares against stable-baselines3
//! (issue 16): the initial weights, then for each of `--updates` SAC
//! updates its batch, its reparameterisation noise, the critics' target,
//! the losses, the gradients each optimiser stepped with and the weights
//! after the update.
//!
//!     cargo run --release -p mes-sac --example sb3_crosscheck -- --out target/sb3-crosscheck/pendulum
//!
//! Options: `--updates N` (100), `--seed S` (0), `--variant twin-q|value-net`
//! (twin-q: SB3's form), `--data pendulum|random` (pendulum: uniform random
//! actions on Pendulum-v1; random: uniform observations and actions,
//! normal rewards, 10% terminal), `--obs-dim`/`--act-dim` (random data
//! only; 8 and 3), `--batch` (256), `--hidden` (256,256).
//!
//! Files (tensors as `[rows, cols]` f32, weights `[in, out]` as everywhere
//! in mes): `config.json`; `init.safetensors` (`actor.*`, `q1.*`, `q2.*`,
//! `q1_target.*`, `q2_target.*` or `v.*`, `v_target.*`, `log_alpha`);
//! `update_NNN.safetensors` for N = 1.. (`batch.*`, `noise.eps`,
//! `noise.eps_next`, `q_target`, `grad.<net>.*`, `grad.log_alpha`,
//! `after.<net>.*`, `after.log_alpha`); `ours.csv`, one row of losses per
//! update.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use mes_env::{Env, Pendulum};
use mes_nn::{Graph, Mlp, Module, Network, Rng, Tensor, seeded_rng, tensors_to_bytes, uniform, write_atomic};
use mes_sac::{Batch, ReplayBuffer, Sac, SacConfig, UpdateTrace, Variant};
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};

type Error = Box<dyn std::error::Error>;

struct Args {
    out: PathBuf,
    updates: usize,
    seed: u64,
    variant: Variant,
    data: String,
    obs_dim: usize,
    act_dim: usize,
    batch: usize,
    hidden: Vec<usize>,
}

fn parse_args() -> Result<Args, Error> {
    let mut a = Args {
        out: PathBuf::from("target/sb3-crosscheck"),
        updates: 100,
        seed: 0,
        variant: Variant::TwinQ,
        data: "pendulum".into(),
        obs_dim: 8,
        act_dim: 3,
        batch: 256,
        hidden: vec![256, 256],
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let value = it.next().ok_or_else(|| format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--out" => a.out = value.into(),
            "--updates" => a.updates = value.parse()?,
            "--seed" => a.seed = value.parse()?,
            "--variant" => {
                a.variant = match value.as_str() {
                    "twin-q" => Variant::TwinQ,
                    "value-net" => Variant::ValueNet,
                    v => return Err(format!("--variant {v}: twin-q or value-net").into()),
                }
            }
            "--data" if value == "pendulum" || value == "random" => a.data = value,
            "--obs-dim" => a.obs_dim = value.parse()?,
            "--act-dim" => a.act_dim = value.parse()?,
            "--batch" => a.batch = value.parse()?,
            "--hidden" => a.hidden = value.split(',').map(str::parse).collect::<Result<_, _>>()?,
            f => return Err(format!("unknown option {f} {value} (see the file's doc)").into()),
        }
    }
    if a.data == "pendulum" {
        (a.obs_dim, a.act_dim) = (3, 1);
    }
    Ok(a)
}

/// Every setting that stable-baselines3's SAC has, at its value there
/// (`SAC("MlpPolicy", ...)` defaults), and what SB3 lacks switched off.
fn config(args: &Args) -> SacConfig {
    let mut c = SacConfig::default();
    c.variant = args.variant;
    c.gamma = 0.99;
    c.tau = 0.005;
    c.batch_size = args.batch;
    c.lr = 3e-4;
    c.hidden = args.hidden.clone();
    c.actor = mes_sac::ActorKind::Mlp;
    c.init_alpha = 1.0;
    c.target_entropy = None;
    c.smoothness = 0.0;
    c.log_std_min = -20.0;
    c.log_std_max = 2.0;
    c.max_grad_norm = None;
    c.critic_warmup_updates = 0;
    c.actor_lr = None;
    c.bc_weight = 0.0;
    c.freeze_experts = false;
    c.expert_anchor = 0.0;
    c
}

/// A replay buffer of 5000 transitions of the chosen data.
fn replay(args: &Args, rng: &mut Rng) -> ReplayBuffer {
    let (obs_dim, act_dim) = (args.obs_dim, args.act_dim);
    let mut buffer = ReplayBuffer::new(5000, obs_dim, act_dim, 0);
    if args.data == "pendulum" {
        let mut env = Pendulum::v1();
        let mut obs = env.reset(Some(args.seed));
        for _ in 0..5000 {
            let a: f32 = rng.random_range(-1.0..1.0);
            let step = env.step(&[2.0 * a]);
            buffer.push(&obs, &[a], step.reward as f32, &step.obs, step.terminated, &[]);
            obs = if step.terminated || step.truncated { env.reset(None) } else { step.obs };
        }
    } else {
        for _ in 0..5000 {
            let s = uniform::<f32>(2, obs_dim, -1.0, 1.0, rng);
            let a = uniform::<f32>(1, act_dim, -1.0, 1.0, rng);
            let r: f32 = StandardNormal.sample(rng);
            let done = rng.random_range(0.0..1.0) < 0.1;
            buffer.push(s.row(0), a.data(), r, s.row(1), done, &[]);
        }
    }
    buffer
}

fn normal(rows: usize, cols: usize, rng: &mut Rng) -> Tensor {
    Tensor::from_fn(rows, cols, |_, _| StandardNormal.sample(rng))
}

fn named<'a>(prefix: &str, net: &'a Mlp, out: &mut Vec<(String, &'a Tensor)>) {
    out.extend(net.param_names().into_iter().map(|n| format!("{prefix}.{n}")).zip(net.params()));
}

fn named_grads<'a>(prefix: &str, net: &Mlp, grads: &'a [Tensor], out: &mut Vec<(String, &'a Tensor)>) {
    out.extend(net.param_names().into_iter().map(|n| format!("{prefix}.{n}")).zip(grads));
}

/// Every network of the agent, named as in the files.
fn nets(sac: &Sac) -> Vec<(&'static str, &Mlp)> {
    let mes_sac::PolicyNet::Mlp(actor) = sac.actor() else { unreachable!("an MLP actor") };
    let (q1, q2) = sac.critics();
    let mut all = vec![("actor", actor), ("q1", q1), ("q2", q2)];
    if let Some((t1, t2)) = sac.critic_targets() {
        all.extend([("q1_target", t1), ("q2_target", t2)]);
    }
    if let (Some(v), Some(t)) = (sac.value_net(), sac.value_target()) {
        all.extend([("v", v), ("v_target", t)]);
    }
    all
}

/// `0.5 mean((Q(s, a) - y)^2)` of one critic.
fn critic_loss(q: &Mlp, batch: &Batch, y: &Tensor) -> f64 {
    let mut g = Graph::new();
    let p = g.constants(q.params());
    let (s, a, yv) = (g.constant(&batch.obs), g.constant(&batch.act), g.constant(y));
    let sa = g.concat(&[s, a]);
    let out = q.forward(&mut g, &p, sa);
    let d = g.sub(out, yv);
    let sq = g.square(d);
    let m = g.mean(sq);
    let half = g.scale(m, 0.5);
    f64::from(g.value(half).item())
}

fn write(path: &Path, tensors: &[(String, &Tensor)], meta: &[(&str, &str)]) -> Result<(), Error> {
    write_atomic(path, &tensors_to_bytes(tensors, meta)?)?;
    Ok(())
}

fn main() -> Result<(), Error> {
    let args = parse_args()?;
    std::fs::create_dir_all(&args.out)?;
    mes_nn::set_threads(1);
    let config = config(&args);
    let mut rng = seeded_rng(args.seed);
    let mut sac = Sac::new(config.clone(), args.obs_dim, args.act_dim, &mut rng)?;
    sac.set_threads(1);
    let buffer = replay(&args, &mut rng);

    let adam = mes_nn::AdamConfig::default();
    let json = serde_json::json!({
        "variant": if args.variant == Variant::TwinQ { "twin_q" } else { "value_net" },
        "data": args.data, "seed": args.seed, "updates": args.updates,
        "obs_dim": args.obs_dim, "act_dim": args.act_dim, "batch": args.batch, "hidden": args.hidden,
        "gamma": config.gamma, "tau": config.tau, "lr": config.lr, "init_alpha": config.init_alpha,
        "target_entropy": -(args.act_dim as f64), "log_std_min": config.log_std_min,
        "log_std_max": config.log_std_max, "adam": {"beta1": adam.beta1, "beta2": adam.beta2, "eps": adam.eps},
    });
    std::fs::write(args.out.join("config.json"), serde_json::to_string_pretty(&json)?)?;

    let log_alpha = Tensor::scalar(sac.log_alpha());
    let mut init = Vec::new();
    for (name, net) in nets(&sac) {
        named(name, net, &mut init);
    }
    init.push(("log_alpha".into(), &log_alpha));
    write(&args.out.join("init.safetensors"), &init, &[])?;

    let mut csv =
        String::from("update,q1_loss,q2_loss,q_loss,v_loss,pi_loss,alpha,alpha_loss,log_alpha_grad,entropy\n");
    for k in 1..=args.updates {
        let batch = buffer.sample(args.batch, &mut rng);
        let (eps, eps_next) = (normal(args.batch, args.act_dim, &mut rng), normal(args.batch, args.act_dim, &mut rng));
        let (q1, q2) = (sac.critics().0.clone(), sac.critics().1.clone());
        let log_alpha_before = f64::from(sac.log_alpha());
        let mut trace = UpdateTrace::default();
        let stats = sac.update_with_noise(&batch, &eps, &eps_next, Some(&mut trace))?;
        let (l1, l2) = (critic_loss(&q1, &batch, &trace.q_target), critic_loss(&q2, &batch, &trace.q_target));
        let h = -(args.act_dim as f64);
        // SB3's `-(log_alpha * (log_pi + H)).mean()`, at the log alpha before the step.
        let alpha_loss = -log_alpha_before * (-stats.entropy + h);
        let g_alpha = trace.log_alpha_grad.unwrap_or(f32::NAN);
        writeln!(
            csv,
            "{k},{l1:e},{l2:e},{:e},{:e},{:e},{:e},{alpha_loss:e},{g_alpha:e},{:e}",
            stats.q_loss, stats.v_loss, stats.pi_loss, stats.alpha, stats.entropy
        )?;

        let (g_alpha, after_alpha) = (Tensor::scalar(g_alpha), Tensor::scalar(sac.log_alpha()));
        let mut t: Vec<(String, &Tensor)> = vec![
            ("batch.obs".into(), &batch.obs),
            ("batch.act".into(), &batch.act),
            ("batch.reward".into(), &batch.reward),
            ("batch.next_obs".into(), &batch.next_obs),
            ("batch.done".into(), &batch.done),
            ("noise.eps".into(), &eps),
            ("noise.eps_next".into(), &eps_next),
            ("q_target".into(), &trace.q_target),
            ("grad.log_alpha".into(), &g_alpha),
            ("after.log_alpha".into(), &after_alpha),
        ];
        let all = nets(&sac);
        let (actor, q1, q2) = (all[0].1, all[1].1, all[2].1);
        named_grads("grad.actor", actor, &trace.actor_grads, &mut t);
        let q1_len = q1.params().len();
        named_grads("grad.q1", q1, &trace.critic_grads[..q1_len], &mut t);
        named_grads("grad.q2", q2, &trace.critic_grads[q1_len..], &mut t);
        if let Some(v) = sac.value_net() {
            named_grads("grad.v", v, &trace.value_grads, &mut t);
        }
        for (name, net) in &all {
            named(&format!("after.{name}"), net, &mut t);
        }
        write(&args.out.join(format!("update_{k:03}.safetensors")), &t, &[])?;
    }
    std::fs::write(args.out.join("ours.csv"), csv)?;
    println!("{} updates written to {}", args.updates, args.out.display());
    Ok(())
}
