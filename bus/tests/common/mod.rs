//! What the bus's shared-memory tests share: a run of their own, removed with its files.

use icd::frames::EstFrame;
use std::path::PathBuf;

/// A run folder of its own (iceoryx2's files under it and under its prefix in /dev/shm),
/// removed with everything in it.
pub struct Run {
    pub id: String,
    pub dir: PathBuf,
}

impl Run {
    pub fn new(tag: &str) -> Run {
        let id = format!("bt{}{tag}", std::process::id());
        let dir = std::env::temp_dir().join(format!("hxb-{id}"));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("supervisor.pid"), std::process::id().to_string()).unwrap();
        Run { id, dir }
    }

    pub fn shm_files(&self) -> Vec<String> {
        let prefix = bus::ports::iox_prefix(&self.id);
        std::fs::read_dir("/dev/shm")
            .map(|d| {
                d.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into_owned()).filter(|n| n.starts_with(&prefix)).collect()
            })
            .unwrap_or_default()
    }
}

impl Drop for Run {
    fn drop(&mut self) {
        // As the supervisor's run files do: the folder, and what the run's prefix names in
        // /dev/shm (a node's management file outlives its ports).
        for f in self.shm_files() {
            let _ = std::fs::remove_file(std::path::Path::new("/dev/shm").join(f));
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

pub fn est(seq: u64) -> EstFrame {
    EstFrame { seq, ..Default::default() }
}
