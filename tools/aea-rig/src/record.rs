//! Recording a run: a `Controller` wrapper that, every frame, accumulates the
//! test-phase figures and, every trace period, hands a trace row to a sink (a CSV file
//! in `aea simulate`, the iceoryx2 telemetry service in `aea plant`, memory for the
//! no-EMS baseline).

use crate::summary::FrameStats;
use crate::trace::{self, N_COLUMNS};
use plant_emulator::ports::{Commands, Controller, Measurements};

/// Where trace rows go.
pub trait TraceSink {
    /// One row of [`trace::COLUMNS`].
    fn row(&mut self, row: &[f32; N_COLUMNS]);
}

/// Rows kept in memory.
#[derive(Debug, Default, Clone)]
pub struct MemorySink(pub Vec<Vec<f32>>);

impl TraceSink for MemorySink {
    fn row(&mut self, row: &[f32; N_COLUMNS]) {
        self.0.push(row.to_vec());
    }
}

/// Rows written to a CSV file (header first); the first write error is kept.
pub struct CsvSink<W: std::io::Write> {
    out: W,
    /// The first I/O error, if any (later rows are dropped and counted).
    pub error: Option<std::io::Error>,
    /// Rows written.
    pub rows: u64,
}

impl<W: std::io::Write> CsvSink<W> {
    /// A sink that has written the header line.
    pub fn new(mut out: W) -> std::io::Result<Self> {
        trace::write_header(&mut out)?;
        Ok(Self {
            out,
            error: None,
            rows: 0,
        })
    }

    /// Flushes and returns the writer, or the first error.
    pub fn finish(mut self) -> std::io::Result<W> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.out.flush()?;
        Ok(self.out)
    }
}

impl<W: std::io::Write> TraceSink for CsvSink<W> {
    fn row(&mut self, row: &[f32; N_COLUMNS]) {
        if self.error.is_none() {
            match trace::write_row(&mut self.out, row) {
                Ok(()) => self.rows += 1,
                Err(e) => self.error = Some(e),
            }
        }
    }
}

/// A controller that records what it and its inner controller do.
pub struct Recording<C, S> {
    /// The controller that decides the commands.
    pub inner: C,
    /// Where trace rows go.
    pub sink: S,
    /// Test-phase figures.
    pub stats: FrameStats,
    every_frames: u64,
}

impl<C: Controller, S: TraceSink> Recording<C, S> {
    /// Records a row every `trace_every_frames` frames (at least 1).
    pub fn new(inner: C, sink: S, stats: FrameStats, trace_every_frames: u64) -> Self {
        Self {
            inner,
            sink,
            stats,
            every_frames: trace_every_frames.max(1),
        }
    }
}

impl<C: Controller, S: TraceSink> Controller for Recording<C, S> {
    fn on_frame(&mut self, frame: u64, t_s: f64, meas: &Measurements, cmd: &mut Commands) {
        self.inner.on_frame(frame, t_s, meas, cmd);
        self.stats.add(meas, cmd);
        if frame.is_multiple_of(self.every_frames) {
            self.sink.row(&trace::row(meas, cmd));
        }
    }
}

/// A borrowed controller behind a trait object, so [`Recording`] can wrap one.
pub struct DynController<'a>(pub &'a mut dyn Controller);

impl Controller for DynController<'_> {
    fn on_frame(&mut self, frame: u64, t_s: f64, meas: &Measurements, cmd: &mut Commands) {
        self.0.on_frame(frame, t_s, meas, cmd);
    }
}
