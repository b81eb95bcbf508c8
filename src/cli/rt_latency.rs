//! `armangle rt-latency`: this machine's wake-up latency at the node's
//! rate and real-time set-up.

use super::args::RtLatencyArgs;
use crate::rt::latency::measure_wake_latency;
use crate::rt::sched::RtOptions;

/// `armangle rt-latency`: the node's wake-up loop with no work
/// ([`measure_wake_latency`]), reported as period error.
pub fn rt_latency(a: RtLatencyArgs) -> Result<(), String> {
    if !(a.seconds.is_finite() && a.seconds > 0.0 && a.seconds <= 86_400.0) {
        return Err(format!("--seconds {} must be in (0, 86400]", a.seconds));
    }
    if a.period_us == 0 {
        return Err("--period-us must be positive".into());
    }
    if let Some(cpu) = a.cpu {
        let allowed = allowed_cpus();
        if !allowed.contains(&cpu) {
            return Err(format!(
                "--cpu {cpu}: this process may run on CPUs {} only",
                cpu_list_text(&allowed)
            ));
        }
    }
    let period_ns = i64::from(a.period_us) * 1000;
    let cycles = ((a.seconds * 1e9 / period_ns as f64).round() as u64).max(1);
    let opts = RtOptions {
        fifo_priority: (a.priority > 0).then_some(a.priority),
        lock_memory: !a.no_mlock,
        cpu: a.cpu,
        cpu_latency_us: (a.cpu_dma_latency_us >= 0).then_some(a.cpu_dma_latency_us),
        deadline_spin_ns: i64::from(a.spin_us) * 1000,
        cache_warm_up: false,
        inject_slow_cycle: None,
    };
    let t0 = std::time::Instant::now();
    let w = measure_wake_latency(opts, period_ns, cycles).map_err(|e| e.to_string())?;
    let wall_s = t0.elapsed().as_secs_f64();
    let h = &w.lateness;
    let us = |q: f64| h.quantile_ns(q) as f64 / 1e3;
    let max_us = h.summary().max_ns as f64 / 1e3;
    let warning = w.setup.warning();
    if a.json {
        let v = serde_json::json!({
            "cycles": h.count(),
            "wall_s": wall_s,
            "wakeups_per_s": h.count() as f64 / wall_s,
            "period_error_us_p50": us(0.5),
            "period_error_us_p99": us(0.99),
            "period_error_us_p99_9": us(0.999),
            "period_error_us_max": max_us,
            "early_wakes": w.early_wakes,
            "setup_warning": warning,
        });
        println!("{v}");
    } else {
        println!(
            "{} wake-ups in {wall_s:.1} s ({:.1}/s); period error p50 {:.0} µs, p99 {:.0} µs, \
             p99.9 {:.0} µs, max {max_us:.0} µs",
            h.count(),
            h.count() as f64 / wall_s,
            us(0.5),
            us(0.99),
            us(0.999)
        );
        if !warning.is_empty() {
            println!("setup: {warning}");
        }
    }
    Ok(())
}

/// The CPUs this process may run on (its affinity mask).
fn allowed_cpus() -> Vec<usize> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; sched_getaffinity
    // writes at most size_of::<cpu_set_t>() bytes into it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return (0..std::thread::available_parallelism().map_or(1, |n| n.get())).collect();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect()
    }
}

/// `0-3,6` for [0, 1, 2, 3, 6].
fn cpu_list_text(cpus: &[usize]) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut i = 0;
    while i < cpus.len() {
        let mut j = i;
        while j + 1 < cpus.len() && cpus[j + 1] == cpus[j] + 1 {
            j += 1;
        }
        parts.push(if i == j {
            cpus[i].to_string()
        } else {
            format!("{}-{}", cpus[i], cpus[j])
        });
        i = j + 1;
    }
    if parts.is_empty() {
        "(none)".into()
    } else {
        parts.join(",")
    }
}
