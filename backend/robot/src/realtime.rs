//! Real-time scheduling for the control threads, where the system allows it.

/// Puts the calling thread under `SCHED_FIFO` at `priority` (1–99) and locks
/// the process's memory, so that neither other work nor paging delays a
/// tick. Needs `CAP_SYS_NICE` (root, or an rtprio limit); without it the
/// thread keeps the normal scheduler and the reason is returned.
///
/// # Errors
/// The system refused; the thread runs on unchanged.
pub fn promote_current_thread(priority: i32) -> Result<(), String> {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: plain system calls on the calling thread with a valid,
        // fully initialised parameter struct.
        unsafe {
            let param = libc::sched_param {
                sched_priority: priority.clamp(1, 99),
            };
            if libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) != 0 {
                return Err(format!(
                    "SCHED_FIFO refused: {}",
                    std::io::Error::last_os_error()
                ));
            }
            // Best effort: a process that may not lock memory still runs.
            let _ = libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE);
        }
        Ok(())
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = priority;
        Err("real-time scheduling is only set up on Linux".into())
    }
}

/// Keeps the calling thread on one CPU (Linux).
///
/// # Errors
/// The system refused, or this is not Linux.
pub fn pin_current_thread(cpu: usize) -> Result<(), String> {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: a zeroed cpu_set_t is valid; CPU_SET writes inside it.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
                return Err(format!(
                    "cannot pin to CPU {cpu}: {}",
                    std::io::Error::last_os_error()
                ));
            }
        }
        Ok(())
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = cpu;
        Err("pinning is only set up on Linux".into())
    }
}
