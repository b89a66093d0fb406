//! GPU benchmarks for tools/gpu-bench.sh: one JSON object per line on stdout.
//!
//! gpu_bench SCENE N STEPS [cpu|hashed]  SCENE: fluid, fluid-dfsph, deformable or haptic; N: moving particles;
//!                                   cpu: the CPU backend; hashed: the GPU with the hashed grid only;
//!                                   lists: the GPU with stored neighbour lists
//!                                   pipelined K: the GPU's pipelined path, K steps per submission
//!                                   (age of the host state and read-back latency reported)
//! gpu_bench grow N0 STEPS           the haptic case from N0 particles through the pipelined path (one
//!                                   step per submission, as a haptic session with a rigid proxy runs),
//!                                   ×1.5 until below real time

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: gpu_bench fluid|fluid-dfsph|deformable|haptic N STEPS [cpu|hashed|lists|pipelined K] | gpu_bench grow N0 STEPS";
    if args.len() < 3 {
        eprintln!("{usage}");
        std::process::exit(2);
    }
    let n: usize = args[1].parse().unwrap_or_else(|_| panic!("{usage}"));
    let steps: usize = args[2].parse().unwrap_or_else(|_| panic!("{usage}"));
    if !tactus_gpu::adapters().is_empty() {
        for a in tactus_gpu::adapters() {
            eprintln!("adapter: {} ({}, {})", a.name, a.backend, a.device_type);
        }
    }
    if args[0] == "grow" {
        let mut n = n as f64;
        loop {
            match tactus_gpu::bench::run_gpu_pipelined("haptic", n as usize, steps, 1) {
                Ok(r) => {
                    println!("{}", r.to_json());
                    if r.real_time_factor < 1.0 {
                        break;
                    }
                }
                Err(e) => {
                    println!("{{\"scene\": \"haptic\", \"requested\": {}, \"error\": \"{}\"}}", n as usize, e.replace('"', "'"));
                    break;
                }
            }
            n *= 1.5;
        }
        return;
    }
    let r = if args.get(3).map(String::as_str) == Some("cpu") {
        tactus_gpu::bench::run_cpu(&args[0], n, steps)
    } else if args.get(3).map(String::as_str) == Some("hashed") {
        let options = tactus_gpu::GpuOptions { timestamps: true, hashed_grid: true, ..Default::default() };
        tactus_gpu::bench::run_gpu_with(&args[0], n, steps, &options)
    } else if args.get(3).map(String::as_str) == Some("pipelined") {
        let k: u32 = args.get(4).and_then(|k| k.parse().ok()).unwrap_or_else(|| panic!("{usage}"));
        tactus_gpu::bench::run_gpu_pipelined(&args[0], n, steps, k)
    } else if args.get(3).map(String::as_str) == Some("lists") {
        let options = tactus_gpu::GpuOptions { timestamps: true, neighbor_lists: true, ..Default::default() };
        tactus_gpu::bench::run_gpu_with(&args[0], n, steps, &options)
    } else {
        tactus_gpu::bench::run_gpu(&args[0], n, steps)
    };
    match r {
        Ok(r) => println!("{}", r.to_json()),
        Err(e) => {
            println!("{{\"scene\": \"{}\", \"requested\": {n}, \"error\": \"{}\"}}", args[0], e.replace('"', "'"));
            std::process::exit(1);
        }
    }
}
