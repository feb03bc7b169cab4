//! Reading beside mapping: a producer thread reads (or simulates) the inputs
//! in order and hands each measurement to the mapping loop over a bounded
//! queue, so the next scans are made while a batch runs, and memory holds at
//! most about a batch of measurements more than reading one at a time did.
//!
//! The loop sees exactly what it saw when it read the inputs itself, in the
//! same order (an input's start, its measurements, its report), so the map
//! is the same byte for byte. Whichever side fails first decides the error:
//! a read error reaches the loop after every measurement read before it,
//! and an error of the loop stops the producer at its next measurement (the
//! loop's error is the run's).

use crate::error::{Error, Result};
use crate::input::{stream_input, InputOptions};
use crate::io::LoadReport;
use crate::measurement::Measurement;
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::{Condvar, Mutex};

/// What the producer hands over, in input order.
pub(super) enum Item {
    /// Input `i` is being read next.
    Start(usize),
    /// A measurement of the input being read.
    Scan(Measurement),
    /// The input is read: what reading it reported.
    Done(LoadReport),
}

/// The most measurement bytes the queue holds before the producer waits
/// (it always takes one, however large): a few batches of lidar turns or
/// depth frames, small beside the map.
const QUEUE_BYTES: usize = 64 << 20;

/// Reads `paths` on a thread of its own while `run` takes each [`Item`] in
/// order from the `next` it is given (None once every input is read; a
/// read error in its place), holding at most `max_items` measurements (and
/// about [`QUEUE_BYTES`]) between the two. Reading starts before `run`
/// does, so what `run` sets up first (an engine to probe) overlaps it.
pub(super) fn read_beside<T>(
    paths: &[PathBuf],
    opts: &InputOptions,
    max_items: usize,
    run: impl FnOnce(&mut dyn FnMut() -> Result<Option<Item>>) -> Result<T>,
) -> Result<T> {
    let queue = Queue::new(max_items.max(1));
    std::thread::scope(|s| {
        let producer = s.spawn(|| {
            if let Err(e) = produce(paths, opts, &queue) {
                queue.fail(e);
            }
            queue.close();
        });
        let ran = run(&mut || queue.pop());
        // The producer stops at its next push once the loop has gone.
        queue.abandon();
        producer
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        ran
    })
}

/// The producer's side: every input read into the queue.
fn produce(paths: &[PathBuf], opts: &InputOptions, queue: &Queue) -> Result<()> {
    for (i, path) in paths.iter().enumerate() {
        queue.push(Item::Start(i))?;
        let report = stream_input(path, opts, &mut |m| queue.push(Item::Scan(m)))?;
        queue.push(Item::Done(report))?;
    }
    Ok(())
}

/// About how many bytes a measurement holds.
fn bytes_of(m: &Measurement) -> usize {
    use std::mem::size_of_val;
    match m {
        Measurement::Laser(l) => size_of_val(l.ranges.as_slice()),
        Measurement::Cloud(c) => size_of_val(c.points.as_slice()),
        Measurement::Sonar(r) => size_of_val(r.as_slice()),
        Measurement::Lidar(l) => size_of_val(l.ranges.as_slice()),
        Measurement::Depth(d) => size_of_val(d.depth.as_slice()),
    }
}

/// A queue bounded in items and bytes, which either side can close.
struct Queue {
    state: Mutex<State>,
    changed: Condvar,
    max_items: usize,
}

struct State {
    items: VecDeque<(Item, usize)>,
    scans: usize,
    bytes: usize,
    /// The producer is done: nothing more will come.
    closed: bool,
    /// Why reading failed, given after every item read before it.
    failed: Option<Error>,
    /// The loop has gone: nothing more will be taken.
    abandoned: bool,
}

impl Queue {
    fn new(max_items: usize) -> Self {
        Queue {
            state: Mutex::new(State {
                items: VecDeque::new(),
                scans: 0,
                bytes: 0,
                closed: false,
                failed: None,
                abandoned: false,
            }),
            changed: Condvar::new(),
            max_items,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        // Neither side panics while holding the lock.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Waits for room (a measurement only: the rest are small), then adds
    /// `item`. Fails once the loop has gone.
    fn push(&self, item: Item) -> Result<()> {
        let size = match &item {
            Item::Scan(m) => bytes_of(m),
            _ => 0,
        };
        let scan = matches!(item, Item::Scan(_));
        let mut s = self.lock();
        while scan
            && !s.abandoned
            && s.scans > 0
            && (s.scans >= self.max_items || s.bytes + size > QUEUE_BYTES)
        {
            s = self.changed.wait(s).unwrap_or_else(|e| e.into_inner());
        }
        if s.abandoned {
            return Err(Error::Cancelled(
                "the mapping loop stopped before reading ended".into(),
            ));
        }
        s.scans += scan as usize;
        s.bytes += size;
        s.items.push_back((item, size));
        self.changed.notify_all();
        Ok(())
    }

    /// The next item, waiting for one; None once the producer is done and
    /// everything it made was taken, or its error if it failed.
    fn pop(&self) -> Result<Option<Item>> {
        let mut s = self.lock();
        loop {
            if let Some((item, size)) = s.items.pop_front() {
                s.scans -= matches!(item, Item::Scan(_)) as usize;
                s.bytes -= size;
                self.changed.notify_all();
                return Ok(Some(item));
            }
            if let Some(e) = s.failed.take() {
                return Err(e);
            }
            if s.closed {
                return Ok(None);
            }
            s = self.changed.wait(s).unwrap_or_else(|e| e.into_inner());
        }
    }

    fn fail(&self, e: Error) {
        self.lock().failed = Some(e);
        self.changed.notify_all();
    }

    fn close(&self) {
        self.lock().closed = true;
        self.changed.notify_all();
    }

    fn abandon(&self) {
        let mut s = self.lock();
        s.abandoned = true;
        s.items.clear();
        self.changed.notify_all();
    }
}
