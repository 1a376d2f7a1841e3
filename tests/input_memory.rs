//! End to end: reading an input costs a small multiple of its size (issue 22: a 69 MB BVH
//! once took 1 GB). The peak resident memory of `kinetrace pose` on a long BVH is measured by
//! a Python parent that runs only that child (`getrusage(RUSAGE_CHILDREN)`), so nothing else
//! the test binary runs is counted.

use crate::common;

/// A BVH made from the shared CMU clip:
/// its hierarchy, and its frames repeated until the file is about `megabytes` MB.
fn long_bvh(dir: &std::path::Path, megabytes: usize) -> Option<std::path::PathBuf> {
    let assets = test_support::require_asset(&["bvh/cmu_131_01.bvh"])?;
    let text = std::fs::read_to_string(assets.join("bvh/cmu_131_01.bvh")).unwrap();
    let (head, motion) = text.split_once("MOTION").unwrap();
    let lines: Vec<&str> = motion.trim().lines().collect();
    let frame_time = lines[1];
    let frames: Vec<&str> = lines[2..].iter().copied().filter(|l| !l.trim().is_empty()).collect();
    let per_copy: usize = frames.iter().map(|l| l.len() + 1).sum();
    let copies = (megabytes << 20) / per_copy + 1;
    let mut out = format!("{head}MOTION\nFrames: {}\n{frame_time}\n", frames.len() * copies);
    for _ in 0..copies {
        for f in &frames {
            out.push_str(f);
            out.push('\n');
        }
    }
    let path = dir.join("long.bvh");
    std::fs::write(&path, out).unwrap();
    Some(path)
}

/// Peak resident memory of `kinetrace args...`, in bytes.
fn peak_rss(args: &[&str]) -> u64 {
    let script = "import resource, subprocess, sys\n\
                  r = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)\n\
                  assert r.returncode == 0, r.stderr.decode()\n\
                  print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)";
    let o = std::process::Command::new("python3")
        .arg("-c")
        .arg(script)
        .arg(env!("CARGO_BIN_EXE_kinetrace"))
        .args(args)
        .output()
        .expect("python3 runs");
    assert!(o.status.success(), "{}", common::stderr(&o));
    common::stdout(&o).trim().parse::<u64>().unwrap() * 1024
}

#[test]
fn a_long_bvh_is_read_in_a_small_multiple_of_its_size() {
    let tmp = tempfile::tempdir().unwrap();
    let Some(bvh) = long_bvh(tmp.path(), 24) else { return };
    let size = std::fs::metadata(&bvh).unwrap().len();
    let peak = peak_rss(&["pose", "--rig", bvh.to_str().unwrap(), "--times", "0,1"]);
    // The process itself (code, runtime) is about 15 MB; the file's bytes are held once while
    // they are parsed, and the clip keeps about 1.4 bytes per byte of motion text.
    let budget = 4 * size + (32 << 20);
    assert!(peak < budget, "peak {} MB for a {} MB BVH (budget {} MB)", peak >> 20, size >> 20, budget >> 20);
    eprintln!("{} MB BVH: peak {} MB ({:.2}x)", size >> 20, peak >> 20, peak as f64 / size as f64);
}
