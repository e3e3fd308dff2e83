//! The time loop of the appendix: Euler steps of the six population arrays (eq. 8-2, 8-3)
//! and the quasi-static posture (eq. 8-4 to 8-6), recorded at every step.
//!
//! One step at time `t` (the appendix's loop variable, `t = 1, 1 + dt, ...`):
//! 1. `WieLeft`, `WieRight` from the schedule; `LMLNormalized = LML - LMLOffset`;
//! 2. all six derivatives from the current state (the printed equations, time constants
//!    as printed: `ELong`, `ILeft`, `IRight`, `IHoop*` divided by `ti` and `tau`, `EHoop`
//!    by `te`);
//! 3. soft end: `ELong`, `EHoop`, `HML`, `LML` times `BoundaryCondLR`;
//! 4. Euler update `X + X' dt (+ sqrt(dt) N ne|ni)`; clip to `[MinOutput, MaxOutput]`
//!    (`HML`, `LML` to `[0, MaxOutput]`);
//! 5. posture: elements 2..n-1 `LML(i) = max(KinLookup(jj, kk), 0.49)` where the tube
//!    schedule applies (everywhere by default), plain `KinLookup` elsewhere; then
//!    `LML = conv(LML, Ehat, 'same')`, `HML = 2 sqrt(0.5^2 - (LML/2)^2) MechBoundaryCond`.

use super::ControllerError;
use super::fastmath::{Fma, sigmoid_with};
use super::kernels::{Conv, boundary_lr, long_flat_offset_hat, mech_boundary};
use super::lookup::KinLookup;
use super::noise::{NOISE_ROWS, NormalRng};
use super::params::ControllerParams;
use super::schedule::ResolvedBlend;
use super::simd;
use super::spectral::{Spectral, fft_len};
use rustfft::num_complex::Complex;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};

/// The recorded arrays, with the appendix's names (`MovieStorage` slots 1-6, 8, 10).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum StateArray {
    /// `ELong`: excitatory populations driving the lengthwise muscles (green in Fig. 38).
    ELong,
    /// `EHoop` (`E_circ` in the text): excitatory populations driving the hoop muscles
    /// (blue).
    EHoop,
    /// `IRight`: inhibitory layer of `ELong` acting through `IhatRight`.
    IRight,
    /// `ILeft`: inhibitory layer of `ELong` acting through `IhatLeft`.
    ILeft,
    /// `IHoopRight`: inhibitory layer of `EHoop` acting through `IhatRight`.
    IHoopRight,
    /// `IHoopLeft`: inhibitory layer of `EHoop` acting through `IhatLeft`.
    IHoopLeft,
    /// `LML`: lengthwise muscle length, the element length (rest 0.5).
    Lml,
    /// `HML`: hoop muscle length, the element height (diameter).
    Hml,
}

impl StateArray {
    /// All arrays, in storage order.
    pub const ALL: [StateArray; 8] = [
        StateArray::ELong,
        StateArray::EHoop,
        StateArray::IRight,
        StateArray::ILeft,
        StateArray::IHoopRight,
        StateArray::IHoopLeft,
        StateArray::Lml,
        StateArray::Hml,
    ];

    /// The appendix's variable name (`ELong`, ..., `LML`, `HML`).
    pub fn name(self) -> &'static str {
        match self {
            StateArray::ELong => "ELong",
            StateArray::EHoop => "EHoop",
            StateArray::IRight => "IRight",
            StateArray::ILeft => "ILeft",
            StateArray::IHoopRight => "IHoopRight",
            StateArray::IHoopLeft => "IHoopLeft",
            StateArray::Lml => "LML",
            StateArray::Hml => "HML",
        }
    }

    /// Parses a [`StateArray::name`].
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.name() == s)
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Where the Euler noise comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Noise<'a> {
    /// `Noise = 0`: the noise-free branch.
    Off,
    /// [`super::noise::NormalRng`] seeded with this value.
    Seeded(u64),
    /// `steps x 6 x worm_length` standard normals (layout in [`super::noise`]).
    External(&'a [f64]),
}

/// What to run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunOptions<'a> {
    /// Number of steps (`RunTime / dt`; the appendix runs 1800).
    pub steps: usize,
    /// Noise source.
    pub noise: Noise<'a>,
}

impl Default for RunOptions<'_> {
    fn default() -> Self {
        RunOptions {
            steps: 1800,
            noise: Noise::Seeded(0),
        }
    }
}

/// A recorded run: every array after every step, flat `steps x n` row-major (row `s` holds
/// the state after step `s + 1` of the appendix, element 1 first).
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerRun {
    /// The parameters of the run.
    pub params: ControllerParams,
    /// Steps recorded.
    pub steps: usize,
    /// Elements per row (`worm_length`).
    pub n_elements: usize,
    /// The loop variable `t` of each step (`1 + s dt`).
    pub time: Vec<f64>,
    /// `WieLeft` used at each step.
    pub wie_left: Vec<f64>,
    /// `WieRight` used at each step.
    pub wie_right: Vec<f64>,
    /// The eight arrays in [`StateArray::ALL`] order, one after the other, in one
    /// allocation, which a dropped run leaves to the next run of the same size
    /// ([`RECORDING_POOL`]).
    data: Vec<f64>,
}

/// The storage of the last dropped recording, for the next run of the same size in this
/// process: a fresh 17 MB buffer costs its zeroing or, freshly mapped, 12 ms of page faults
/// on the benchmark machine, a tenth of which is the whole rest of a run. One buffer at
/// most is kept.
static RECORDING_POOL: Mutex<Option<Vec<f64>>> = Mutex::new(None);

/// A recording buffer of `len` values (contents unspecified: every value is written).
fn recording_buffer(len: usize) -> Vec<f64> {
    let pooled = RECORDING_POOL.lock().ok().and_then(|mut p| p.take());
    match pooled {
        Some(v) if v.len() == len => v,
        _ => vec![0.0; len],
    }
}

impl Drop for ControllerRun {
    fn drop(&mut self) {
        let data = std::mem::take(&mut self.data);
        // Small recordings are cheap to allocate; keeping them would only hold memory.
        if data.len() >= 1 << 16
            && let Ok(mut pool) = RECORDING_POOL.lock()
        {
            *pool = Some(data);
        }
    }
}

impl ControllerRun {
    /// A run from stored arrays (e.g. read back from a table, or made by hand): `arrays`
    /// in [`StateArray::ALL`] order, each `time.len() x params.worm_length`.
    pub fn from_parts(
        params: ControllerParams,
        time: Vec<f64>,
        wie_left: Vec<f64>,
        wie_right: Vec<f64>,
        arrays: [Vec<f64>; 8],
    ) -> Result<Self, ControllerError> {
        params.validate()?;
        let steps = time.len();
        let n = params.worm_length;
        if wie_left.len() != steps || wie_right.len() != steps {
            return Err(ControllerError::InsufficientData(format!(
                "wie_left/wie_right have {}/{} values for {steps} steps",
                wie_left.len(),
                wie_right.len()
            )));
        }
        for (a, v) in StateArray::ALL.iter().zip(&arrays) {
            if v.len() != steps * n {
                return Err(ControllerError::InsufficientData(format!(
                    "{} has {} values, expected {steps} x {n}",
                    a.name(),
                    v.len()
                )));
            }
        }
        Ok(ControllerRun {
            params,
            steps,
            n_elements: n,
            time,
            wie_left,
            wie_right,
            data: arrays.concat(),
        })
    }

    /// The whole array, `steps x n_elements` row-major.
    pub fn array(&self, a: StateArray) -> &[f64] {
        let len = self.steps * self.n_elements;
        &self.data[a.index() * len..(a.index() + 1) * len]
    }

    /// The array after step `s + 1` (0-based row `s`).
    pub fn row(&self, a: StateArray, s: usize) -> &[f64] {
        let n = self.n_elements;
        &self.array(a)[s * n..(s + 1) * n]
    }

    /// Sum over the elements after step `s + 1` (the checkpoints).
    pub fn row_sum(&self, a: StateArray, s: usize) -> f64 {
        self.row(a, s).iter().sum()
    }

    /// `value[step][element]` accessor.
    pub fn get(&self, a: StateArray, s: usize, e: usize) -> f64 {
        self.array(a)[s * self.n_elements + e]
    }
}

/// Runs the controller: validates `params`, builds kernels and the look-up table, and
/// records every step.
pub fn run(params: &ControllerParams, opts: &RunOptions) -> Result<ControllerRun, ControllerError> {
    let n = params.worm_length;
    let steps = opts.steps;
    let mut rec = ControllerRun {
        params: params.clone(),
        steps,
        n_elements: n,
        time: Vec::with_capacity(steps),
        wie_left: Vec::with_capacity(steps),
        wie_right: Vec::with_capacity(steps),
        data: recording_buffer(StateArray::ALL.len() * steps * n),
    };
    let mut s = 0;
    run_observed(params, opts, |step| {
        rec.time.push(step.time);
        rec.wie_left.push(step.wie_left);
        rec.wie_right.push(step.wie_right);
        for a in StateArray::ALL {
            let at = (a.index() * steps + s) * n;
            rec.data[at..at + n].copy_from_slice(step.state(a));
        }
        s += 1;
    })?;
    Ok(rec)
}

/// The state after one step, lent to [`run_observed`]'s callback.
#[derive(Debug, Clone, Copy)]
pub struct StepView<'a> {
    engine: &'a Engine,
    /// The loop variable `t` of the step.
    pub time: f64,
    /// `WieLeft` used in the step.
    pub wie_left: f64,
    /// `WieRight` used in the step.
    pub wie_right: f64,
}

impl StepView<'_> {
    /// An array after the step, element 1 first.
    pub fn state(&self, a: StateArray) -> &[f64] {
        self.engine.state(a)
    }
}

/// Runs the controller like [`run`] but hands each step's state to `observe` instead of
/// recording it: for measures that need a few arrays or a summary (a sweep cell keeps one
/// array after the transients), without the memory of a full recording.
///
/// A seeded run of at least 64 steps, called outside a rayon pool on a machine with two or
/// more cores, draws its noise on a second thread that stays ahead by two blocks of 32 steps
/// and waits by yielding: that core stays busy until the run ends, however slow `observe`
/// is. Inside a rayon pool (a sweep) the noise is drawn on the run's own thread. The results
/// are the same either way.
pub fn run_observed(
    params: &ControllerParams,
    opts: &RunOptions,
    mut observe: impl FnMut(StepView<'_>),
) -> Result<(), ControllerError> {
    let mut engine = Engine::new(params)?;
    engine.run(opts, |engine, time, (wie_left, wie_right)| {
        observe(StepView {
            engine,
            time,
            wie_left,
            wie_right,
        })
    })
}

/// Working state of a run. The network convolutions run through [`Spectral`], the posture
/// convolution directly on the zero-padded `post`.
#[derive(Debug, Clone)]
pub(crate) struct Engine {
    p: ControllerParams,
    n: usize,
    r: usize,
    ehat: Conv,
    spectral: Spectral,
    /// Kernel spectra (scaled by `1/len`): `Ehat`, `EhatLarge`, `IhatLeft`, `IhatRight`,
    /// `IhatCenter`.
    k_e: Vec<Complex<f64>>,
    k_el: Vec<Complex<f64>>,
    k_left: Vec<Complex<f64>>,
    k_right: Vec<Complex<f64>>,
    k_center: Vec<Complex<f64>>,
    blr: Vec<f64>,
    mech: Vec<f64>,
    lookup: Arc<KinLookup>,
    /// Scratch table indices of the posture look-up.
    lookup_index: Vec<u32>,
    /// `n` ones: the soft-end factor of the arrays without soft ends.
    ones: Vec<f64>,
    blend: ResolvedBlend,
    /// Population arrays, `[ELong, EHoop, IRight, ILeft, IHoopRight, IHoopLeft]`.
    pop: [Vec<f64>; 6],
    lml: Vec<f64>,
    hml: Vec<f64>,
    /// Scratch inputs: negative and positive parts of LMLNormalized.
    tmp: [Vec<f64>; 2],
    /// Padded posture LML (input of the direct `Ehat` convolution).
    post: Vec<f64>,
    /// Spectra of `ELong + i EHoop`, `ILeft + i IHoopLeft`, `IRight + i IHoopRight`,
    /// `lneg + i lpos`.
    spec: [Vec<Complex<f64>>; 4],
    /// The five inverse FFTs (two convolutions each, see `network_convolutions` and
    /// `stretch_convolution`).
    out: [Vec<Complex<f64>>; 5],
    /// The six derivatives (sigmoid arguments first), `6 n` values in population order,
    /// one buffer so that the sigmoid runs as one loop.
    deriv: Vec<f64>,
}

/// One population array's update after its derivative `d`: `x = x soft + d dt`, then
/// `+ sdt z amp` (`NOISY`), then clipped to `[lo, hi]` (`CLIP`), element by element in that
/// order (the appendix's).
#[inline(always)]
#[allow(clippy::type_complexity)]
fn integrate<const NOISY: bool, const CLIP: bool>(
    (x, d, soft, z, dt, sdt, amp, lo, hi): (
        &mut [f64],
        &[f64],
        &[f64],
        &[f64],
        f64,
        f64,
        f64,
        f64,
        f64,
    ),
) {
    let n = x.len();
    let (d, soft, z) = (&d[..n], &soft[..n], &z[..n]);
    for i in 0..n {
        let mut v = x[i] * soft[i];
        v += d[i] * dt;
        if NOISY {
            v += sdt * z[i] * amp;
        }
        if CLIP {
            v = v.max(lo).min(hi);
        }
        x[i] = v;
    }
}

/// Where the time loop takes each step's noise from.
enum Feed<'a> {
    /// The noise-free branch.
    Off,
    /// `steps x 6 x n` normals supplied by the caller.
    External(&'a [f64]),
    /// A generator on this thread, filling one step's buffer at a time.
    Inline(NormalRng, Vec<f64>),
    /// Blocks of [`NOISE_BLOCK_STEPS`] steps from a generator on another core
    /// ([`produce_noise`]); the same sequence as `Inline` with the same seed.
    Thread {
        filled: Receiver<Vec<f64>>,
        empty: SyncSender<Vec<f64>>,
        block: Vec<f64>,
        pos: usize,
    },
}

/// Steps of noise per block handed from the producer thread (230 kB at 150 elements: in
/// L2, and few enough hand-overs that the channel costs nothing).
const NOISE_BLOCK_STEPS: usize = 32;
/// Filled blocks the producer may run ahead by.
const NOISE_BLOCKS_IN_FLIGHT: usize = 2;

/// Whether a seeded run draws its noise on a second thread: when a second core is there to
/// run it, and the run is not itself one of many on a rayon pool (a sweep already keeps
/// every core busy, and would only add threads). The draws are the same either way.
fn noise_thread_worthwhile(steps: usize) -> bool {
    steps >= 2 * NOISE_BLOCK_STEPS
        && rayon::current_thread_index().is_none()
        && std::thread::available_parallelism().is_ok_and(|c| c.get() > 1)
}

/// The producer of [`Feed::Thread`]: `steps` steps of noise from `NormalRng::new(seed)`, in
/// blocks, reusing the blocks the consumer hands back. Stops when the consumer hangs up.
fn produce_noise(
    seed: u64,
    steps: usize,
    per_step: usize,
    filled: &SyncSender<Vec<f64>>,
    empty: &Receiver<Vec<f64>>,
) {
    let mut rng = NormalRng::new(seed);
    let mut left = steps;
    while left > 0 {
        let k = left.min(NOISE_BLOCK_STEPS);
        let mut block = empty.try_recv().unwrap_or_default();
        block.resize(k * per_step, 0.0);
        rng.fill(&mut block);
        // Wait for room by yielding rather than sleeping in `send`: a sleeping producer
        // must be woken by the run's thread (a system call on its critical path) and, on a
        // virtual machine, its idle CPU woken by the host, which at times took longer than
        // the two blocks of slack.
        loop {
            match filled.try_send(block) {
                Ok(()) => break,
                Err(TrySendError::Full(b)) => {
                    block = b;
                    std::thread::yield_now();
                }
                Err(TrySendError::Disconnected(_)) => return,
            }
        }
        left -= k;
    }
}

const EL: usize = 0;
const EH: usize = 1;
const IR: usize = 2;
const IL: usize = 3;
const IHR: usize = 4;
const IHL: usize = 5;

/// Engine population slot of each noise row (the appendix's `NoiseVector(:, k)` order:
/// ELong, IRight, ILeft, EHoop, IHoopRight, IHoopLeft).
const NOISE_SLOT: [usize; NOISE_ROWS] = [EL, IR, IL, EH, IHR, IHL];

impl Engine {
    pub(crate) fn new(p: &ControllerParams) -> Result<Self, ControllerError> {
        p.validate()?;
        let n = p.worm_length;
        let r = p.excitatory_radius;
        let taps = |spread, shift| long_flat_offset_hat(spread, r, shift);
        let mut spectral = Spectral::new(fft_len(n, r));
        let len = spectral.len();
        let ehat = taps(p.espread, 0.0);
        Ok(Engine {
            ehat: Conv::new(&ehat),
            k_e: spectral.kernel(&ehat),
            k_el: spectral.kernel(&taps(p.espread_large, 0.0)),
            k_left: spectral.kernel(&taps(p.ispread, p.offset_left)),
            k_right: spectral.kernel(&taps(p.ispread, p.offset_right)),
            k_center: spectral.kernel(&taps(p.ispread, p.offset_center)),
            spectral,
            blr: boundary_lr(n, p.lr_spread),
            mech: mech_boundary(n, p.circumcision),
            lookup: KinLookup::shared(p.kin_res, p.spring_constant, p.rest_length)?,
            lookup_index: vec![0; n],
            ones: vec![1.0; n],
            blend: p.blend.resolve(p),
            pop: [
                vec![p.init_e; n],
                vec![p.init_e; n],
                vec![p.init_i; n],
                vec![p.init_i; n],
                vec![p.init_i; n],
                vec![p.init_i; n],
            ],
            lml: vec![p.init_lml; n],
            hml: vec![p.init_hml; n],
            tmp: std::array::from_fn(|_| vec![0.0; n]),
            // `r` zeros before the posture, `r` plus the convolution's tail room after.
            post: vec![0.0; n + 2 * r + Conv::tail_room(n)],
            spec: std::array::from_fn(|_| vec![Complex::new(0.0, 0.0); len]),
            out: std::array::from_fn(|_| vec![Complex::new(0.0, 0.0); len]),
            deriv: vec![0.0; 6 * n],
            p: p.clone(),
            n,
            r,
        })
    }

    /// The current value of an array.
    pub(crate) fn state(&self, a: StateArray) -> &[f64] {
        match a {
            StateArray::Lml => &self.lml,
            StateArray::Hml => &self.hml,
            _ => &self.pop[a.index()],
        }
    }

    /// Runs `opts.steps` steps, calling `after(engine, t, (WieLeft, WieRight))` after each.
    pub(crate) fn run(
        &mut self,
        opts: &RunOptions,
        mut after: impl FnMut(&Engine, f64, (f64, f64)),
    ) -> Result<(), ControllerError> {
        let n = self.n;
        let per_step = NOISE_ROWS * n;
        let steps = opts.steps;
        match opts.noise {
            Noise::Off => self.steps(steps, &mut Feed::Off, &mut after),
            Noise::External(data) => {
                let needed = steps * per_step;
                if data.len() < needed {
                    return Err(ControllerError::NoiseTooShort {
                        got: data.len(),
                        needed,
                        steps,
                        n,
                    });
                }
                self.steps(steps, &mut Feed::External(data), &mut after)
            }
            Noise::Seeded(seed) if noise_thread_worthwhile(steps) => {
                let (filled_tx, filled_rx) = sync_channel::<Vec<f64>>(NOISE_BLOCKS_IN_FLIGHT);
                let (empty_tx, empty_rx) = sync_channel::<Vec<f64>>(NOISE_BLOCKS_IN_FLIGHT + 2);
                std::thread::scope(|scope| {
                    scope
                        .spawn(move || produce_noise(seed, steps, per_step, &filled_tx, &empty_rx));
                    let mut feed = Feed::Thread {
                        filled: filled_rx,
                        empty: empty_tx,
                        block: Vec::new(),
                        pos: 0,
                    };
                    // Dropping the feed (at the end or on an error) closes the channels, which
                    // ends the producer before the scope joins it.
                    self.steps(steps, &mut feed, &mut after)
                })
            }
            Noise::Seeded(seed) => {
                let rng = NormalRng::new(seed);
                self.steps(
                    steps,
                    &mut Feed::Inline(rng, vec![0.0; per_step]),
                    &mut after,
                )
            }
        }
    }

    /// The time loop, with each step's noise from `feed`.
    fn steps(
        &mut self,
        steps: usize,
        feed: &mut Feed<'_>,
        after: &mut impl FnMut(&Engine, f64, (f64, f64)),
    ) -> Result<(), ControllerError> {
        let per_step = NOISE_ROWS * self.n;
        for s in 0..steps {
            let t = 1.0 + s as f64 * self.p.dt;
            let wie = self
                .p
                .wie_schedule
                .at(t, (self.p.wie_left, self.p.wie_right));
            let z = match feed {
                Feed::Off => None,
                Feed::External(data) => Some(&data[s * per_step..(s + 1) * per_step]),
                Feed::Inline(rng, buf) => {
                    rng.fill(buf);
                    Some(&buf[..])
                }
                Feed::Thread {
                    filled,
                    empty,
                    block,
                    pos,
                } => {
                    if *pos == block.len() {
                        let next = filled.recv().map_err(|_| ControllerError::NoiseThread)?;
                        // Hand the used block back for refilling (dropped if the producer
                        // is done).
                        let _ = empty.try_send(std::mem::replace(block, next));
                        *pos = 0;
                    }
                    let z = &block[*pos..*pos + per_step];
                    *pos += per_step;
                    Some(z)
                }
            };
            simd::engine_step(self, t, wie, z);
            after(self, t, wie);
        }
        Ok(())
    }

    /// One appendix step at time `t`, in the order of the module doc. Inlined into
    /// [`simd::engine_step`]'s two copies (baseline and AVX2 + FMA), and so are its steps.
    #[inline(always)]
    pub(crate) fn step_impl<F: Fma>(&mut self, t: f64, wie: (f64, f64), noise: Option<&[f64]>) {
        let (_, _, any_sense) = self.blend.at(t);
        // With no sensory share anywhere (the open loop) the stretch convolutions are
        // multiplied by zero: skip them (adding the signed zeros they give changes nothing).
        let sensing = self.p.sense_strength != 0.0 && any_sense;
        self.stretch_inputs();
        self.network_convolutions(wie);
        self.stretch_convolution(sensing);
        self.sigmoid_arguments(t, wie);
        self.derivatives::<F>();
        self.euler_step(noise);
        self.lml_ends();
        self.posture::<F>(t);
    }

    /// The stretch inputs: the negative and positive parts of `LMLNormalized = LML -
    /// LMLOffset`, into `tmp`.
    #[inline(always)]
    fn stretch_inputs(&mut self) {
        let p = &self.p;
        let [lneg, lpos] = &mut self.tmp;
        for ((neg, pos), l) in lneg.iter_mut().zip(lpos.iter_mut()).zip(&self.lml) {
            let v = l - p.lml_offset;
            *neg = v.min(0.0);
            *pos = v.max(0.0);
        }
    }

    /// The network convolutions of the six populations as FFT convolutions, into the first
    /// four `out` buffers: 3 forward and 4 inverse FFTs.
    #[inline(always)]
    fn network_convolutions(&mut self, (wl, wr): (f64, f64)) {
        let n = self.n;
        let p = &self.p;
        let pop = |k: usize| &self.pop[k][..n];
        let [z_e, z_left, z_right, _] = &mut self.spec;
        let sp = &mut self.spectral;
        sp.forward_pair(pop(EL), pop(EH), z_e);
        sp.forward_pair(pop(IL), pop(IHL), z_left);
        sp.forward_pair(pop(IR), pop(IHR), z_right);
        // The convolutions stay in their complex buffers, real and imaginary parts read by
        // the derivative loop: `o_e` = Ehat * (ELong, EHoop), `o_inh` = the summed
        // inhibition of (ELong, EHoop), `o_left` = IhatCenter * (ILeft, IHoopLeft),
        // `o_right` = IhatCenter * (IRight, IHoopRight), `o_stretch` = Ehat * (lneg, lpos)
        // ([`Engine::stretch_convolution`]).
        let [o_e, o_inh, o_left, o_right, _] = &mut self.out;
        for ((o, z), k) in o_e.iter_mut().zip(z_e.iter()).zip(&self.k_e) {
            *o = z * k;
        }
        sp.inverse(o_e);
        // The descending and cross inhibition of ELong (real part) and EHoop (imaginary):
        // WieCross EhatLarge * ihavg + WieLeft IhatLeft * ILeft + WieRight IhatRight * IRight,
        // and the same with iavg, IHoopLeft, IHoopRight. The spectrum of
        // `ihavg + i iavg = i conj(x)`, `x = (ILeft + IRight)/2 + i (IHoopLeft + IHoopRight)/2`,
        // is `i conj(X[-k])`, and `X = (z_left + z_right)/2`: no FFT of its own.
        let wc = p.wie_cross;
        let len = o_inh.len();
        for i in 0..len {
            let j = (len - i) % len;
            let x = (z_left[j] + z_right[j]) * 0.5;
            let avg = Complex::new(x.im, x.re);
            o_inh[i] = self.k_el[i] * avg * wc
                + self.k_left[i] * z_left[i] * wl
                + self.k_right[i] * z_right[i] * wr;
        }
        sp.inverse(o_inh);
        for ((o, z), k) in o_left.iter_mut().zip(z_left.iter()).zip(&self.k_center) {
            *o = z * k;
        }
        sp.inverse(o_left);
        for ((o, z), k) in o_right.iter_mut().zip(z_right.iter()).zip(&self.k_center) {
            *o = z * k;
        }
        sp.inverse(o_right);
    }

    /// The stretch convolution `o_stretch` = Ehat * (lneg, lpos), the last `out` buffer;
    /// zeros when no element senses (`sensing` false).
    #[inline(always)]
    fn stretch_convolution(&mut self, sensing: bool) {
        let [_, _, _, z_l] = &mut self.spec;
        let [_, _, _, _, o_stretch] = &mut self.out;
        let sp = &mut self.spectral;
        if sensing {
            sp.forward_pair(&self.tmp[0], &self.tmp[1], z_l);
            for ((o, z), k) in o_stretch.iter_mut().zip(z_l.iter()).zip(&self.k_e) {
                *o = z * k;
            }
            sp.inverse(o_stretch);
        } else {
            o_stretch.fill(Complex::new(0.0, 0.0));
        }
    }

    /// The six sigmoid arguments of eq. 8-2, 8-3 (network drive, times the network share
    /// `g`, plus the sensory drive, times the sensory share, all times `alpha`) into `deriv`,
    /// in population order.
    #[inline(always)]
    fn sigmoid_arguments(&mut self, t: f64, (wl, wr): (f64, f64)) {
        let n = self.n;
        let p = &self.p;
        let (g, sense, _) = self.blend.at(t);
        let (alpha, cpg, ss) = (p.alpha, p.cpg_strength, p.sense_strength);
        // Sigmoid arguments first (a loop LLVM vectorises), then the exponentials, then the
        // derivatives. Every slice is cut to exactly `n` so that the loops carry no bounds
        // checks, which would keep them scalar.
        let (g, sense) = (&g[..n], &sense[..n]);
        let [o_e, o_inh, o_left, o_right, o_stretch] = &self.out;
        let (o_e, o_inh, o_left, o_right, o_stretch) = (
            &o_e[..n],
            &o_inh[..n],
            &o_left[..n],
            &o_right[..n],
            &o_stretch[..n],
        );
        let (a_el, rest) = self.deriv.split_at_mut(n);
        let (a_eh, rest) = rest.split_at_mut(n);
        let (a_ir, rest) = rest.split_at_mut(n);
        let (a_il, rest) = rest.split_at_mut(n);
        let (a_ihr, a_ihl) = rest.split_at_mut(n);
        let (a_el, a_eh, a_ir, a_il, a_ihr, a_ihl) = (
            &mut a_el[..n],
            &mut a_eh[..n],
            &mut a_ir[..n],
            &mut a_il[..n],
            &mut a_ihr[..n],
            &mut a_ihl[..n],
        );
        for i in 0..n {
            let (c_el, c_eh) = (o_e[i].re, o_e[i].im);
            let (inh_el, inh_eh) = (o_inh[i].re, o_inh[i].im);
            let (c_il_c, c_ihl_c) = (o_left[i].re, o_left[i].im);
            let (c_ir_c, c_ihr_c) = (o_right[i].re, o_right[i].im);
            let (c_lneg, c_lpos) = (o_stretch[i].re, o_stretch[i].im);
            // Ehat * LMLNormalized, by linearity.
            let c_ln = c_lneg + c_lpos;
            let gi = g[i];
            let sg = ss * sense[i];
            let net = cpg * (p.wee_long * gi * c_el - inh_el);
            let sens = sg * (-p.we_lml * c_ln.min(0.0));
            a_el[i] = alpha * (net + sens);

            let net = cpg * (p.wei * gi * c_el - p.wii * c_ir_c);
            a_ir[i] = alpha * (net + sg * (-wl * c_lneg));

            let net = cpg * (p.wei * gi * c_el - p.wii * c_il_c);
            a_il[i] = alpha * (net + sg * (-wr * c_lneg));

            let net = cpg * (p.wee_hoop * gi * c_eh - inh_eh);
            let sens = sg * (p.we_lml * c_ln.max(0.0));
            a_eh[i] = alpha * (net + sens);

            let net = cpg * (p.wei * gi * c_eh - p.wii * c_ihr_c);
            a_ihr[i] = alpha * (net + sg * (wl * c_lpos));

            let net = cpg * (p.wei * gi * c_eh - p.wii * c_ihl_c);
            a_ihl[i] = alpha * (net + sg * (wr * c_lpos));
        }
    }

    /// The six derivatives in `deriv`: the sigmoid of each argument minus the population,
    /// divided by its time constants (`EHoop` by `te`, the others by `ti` and `tau`).
    #[inline(always)]
    fn derivatives<F: Fma>(&mut self) {
        let n = self.n;
        let p = &self.p;
        for v in self.deriv.iter_mut() {
            *v = sigmoid_with::<F>(*v);
        }
        for (k, d) in self.deriv.chunks_exact_mut(n).enumerate() {
            let x = &self.pop[k][..n];
            let d = &mut d[..n];
            // Dividing by a time constant of 1 is exact: skipping it keeps the bits and
            // saves a vector division per element (the presets have te = ti = 1).
            let (first, second) = if k == EH { (p.te, 1.0) } else { (p.ti, p.tau) };
            match (first == 1.0, second == 1.0) {
                (true, true) => {
                    for (d, x) in d.iter_mut().zip(x) {
                        *d -= x;
                    }
                }
                (true, false) => {
                    for (d, x) in d.iter_mut().zip(x) {
                        *d = (-x + *d) / second;
                    }
                }
                (false, true) => {
                    for (d, x) in d.iter_mut().zip(x) {
                        *d = (-x + *d) / first;
                    }
                }
                (false, false) => {
                    for (d, x) in d.iter_mut().zip(x) {
                        *d = (-x + *d) / first / second;
                    }
                }
            }
        }
    }

    /// The Euler update of the six population arrays from `deriv`, with their soft ends,
    /// noise (`noise`: one step's normals, `None` for the noise-free branch) and clip.
    #[inline(always)]
    fn euler_step(&mut self, noise: Option<&[f64]>) {
        let n = self.n;
        let p = &self.p;
        // Soft ends, Euler step, noise and clipping in one pass per array, in the printed
        // order for each element: `x BoundaryCondLR` (ELong and EHoop), `+ x' dt`,
        // `+ sqrt(dt) N n`, `min(max(., MinOutput), MaxOutput)`.
        let dt = p.dt;
        let sdt = dt.sqrt();
        let (lo, hi) = (p.min_output, p.max_output);
        for (k, d) in self.deriv.chunks_exact(n).enumerate() {
            let soft = if p.soft_end_boundary && (k == EL || k == EH) {
                &self.blr[..n]
            } else {
                &self.ones[..n]
            };
            let x = &mut self.pop[k][..n];
            let row = NOISE_SLOT.iter().position(|&slot| slot == k).unwrap_or(0);
            let amp = if k == EL || k == EH { p.ne } else { p.ni };
            // Without noise `z` is never read; any slice of length n does.
            let z = noise.map_or(soft, |z| &z[row * n..(row + 1) * n]);
            let args = (x, d, soft, z, dt, sdt, amp, lo, hi);
            match (noise.is_some(), p.clipped) {
                (true, true) => integrate::<true, true>(args),
                (true, false) => integrate::<true, false>(args),
                (false, true) => integrate::<false, true>(args),
                (false, false) => integrate::<false, false>(args),
            }
        }
    }

    /// The soft ends and the clip of `LML`'s two end elements.
    #[inline(always)]
    fn lml_ends(&mut self) {
        let n = self.n;
        let p = &self.p;
        let hi = p.max_output;
        // HML is recomputed from the new LML below, and of LML only the two end elements
        // survive the posture: the soft ends and the clip are applied to those alone.
        for i in [0, n - 1] {
            let mut v = self.lml[i];
            if p.soft_end_boundary {
                v *= self.blr[i];
            }
            if p.clipped {
                v = v.max(0.0).min(hi);
            }
            self.lml[i] = v;
        }
    }

    /// The quasi-static posture (eq. 8-4 to 8-6): `LML` of elements 2..n-1 from the
    /// look-up table (at least `min_length` where the tube schedule applies), the spatial
    /// smoothing `LML = conv(LML, Ehat, 'same')`, and `HML` from `LML`.
    #[inline(always)]
    fn posture<F: Fma>(&mut self, t: f64) {
        let n = self.n;
        let r = self.r;
        let p = &self.p;
        // Posture of elements 2..n-1 from the look-up table, then the spatial smoothing.
        let post = &mut self.post;
        post[r] = self.lml[0];
        post[r + n - 1] = self.lml[n - 1];
        let (el, eh) = (&self.pop[EL][1..n - 1], &self.pop[EH][1..n - 1]);
        let inner = &mut post[r + 1..r + n - 1];
        self.lookup
            .lookup_slices(el, eh, &mut self.lookup_index, inner);
        for (i, o) in inner.iter_mut().enumerate() {
            // Element i + 2 in the appendix's 1-based numbering.
            if p.tube.constrained(i + 2, t) {
                *o = o.max(p.min_length);
            }
        }
        self.ehat.apply::<F>(post, &mut self.lml);
        for ((h, &l), &m) in self.hml.iter_mut().zip(&self.lml).zip(&self.mech) {
            let half = l / 2.0;
            *h = 2.0 * (0.5f64 * 0.5 - half * half).sqrt() * m;
        }
    }
}
