//! `vti top`: a live terminal view of a running daemon, redrawn in place — what `vti status`
//! prints, plus the rates measured between two looks (vehicle ticks and soil steps per second,
//! deadline misses per second), a history of the soil rate, and how far each wheel's client is
//! behind the daemon's tick. The Stats pages are read on a thread of their own, so the screen
//! answers q / Esc / Ctrl-C at once even while the daemon is away; when it goes away the view
//! says so, keeps the last figures and connects again when a daemon comes back.

use crate::cli::TopArgs;
use crate::status::{fetch, timeout, DaemonView};
use anyhow::{Context, Result};
use iceoryx2::prelude::ipc;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Color, Modifier, Style, Stylize};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph, Row, Sparkline, Table};
use ratatui::Frame;
use std::collections::VecDeque;
use std::io::IsTerminal;
use std::sync::mpsc;
use std::time::{Duration, Instant};
use vti_client::Client;

/// How many soil-rate samples the history keeps (wider than any terminal's sparkline).
const HISTORY: usize = 512;

/// One look at the daemon, or why there was none.
type Look = Result<DaemonView, String>;

/// Rates between two looks.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Rates {
    pub vehicle_hz: f64,
    pub soil_hz: f64,
    pub misses_per_s: f64,
    pub rejected_per_s: f64,
}

impl Rates {
    fn between(a: &DaemonView, b: &DaemonView, dt_s: f64) -> Rates {
        let per_s = |x: u64, y: u64| y.saturating_sub(x) as f64 / dt_s;
        Rates {
            vehicle_hz: per_s(a.tick, b.tick),
            soil_hz: per_s(a.soil_steps(), b.soil_steps()),
            misses_per_s: per_s(a.misses(), b.misses()),
            rejected_per_s: per_s(a.rejected(), b.rejected()),
        }
    }
}

/// What the screen shows.
#[derive(Debug)]
pub struct Top {
    instance: String,
    interval: Duration,
    view: Option<(Instant, DaemonView)>,
    rates: Option<Rates>,
    /// Soil steps per second, oldest first.
    history: VecDeque<u64>,
    /// Why the last look failed (the daemon is away), and since when.
    down: Option<(Instant, String)>,
}

impl Top {
    pub fn new(instance: &str, interval: Duration) -> Top {
        Top { instance: instance.into(), interval, view: None, rates: None, history: VecDeque::new(), down: None }
    }

    /// Takes one look made at `at`.
    pub fn update(&mut self, at: Instant, look: Look) {
        match look {
            Ok(v) => {
                self.down = None;
                self.rates = match &self.view {
                    // A daemon that started again counts from 0: no rate across it.
                    Some((t0, prev)) if v.tick >= prev.tick && at > *t0 => {
                        Some(Rates::between(prev, &v, at.duration_since(*t0).as_secs_f64()))
                    }
                    _ => None,
                };
                if let Some(r) = self.rates {
                    if self.history.len() == HISTORY {
                        self.history.pop_front();
                    }
                    self.history.push_back(r.soil_hz.round() as u64);
                }
                self.view = Some((at, v));
            }
            Err(e) => {
                match &mut self.down {
                    Some(d) => d.1 = e,
                    None => self.down = Some((at, e)),
                }
                self.rates = None;
            }
        }
    }

    /// Draws the whole screen.
    pub fn draw(&self, f: &mut Frame<'_>, now: Instant) {
        let [head, spark, table, foot] =
            Layout::vertical([Constraint::Length(8), Constraint::Length(5), Constraint::Min(3), Constraint::Length(1)])
                .areas(f.area());
        f.render_widget(Paragraph::new(self.head_lines(now)), head);
        let width = spark.width.saturating_sub(2) as usize;
        let recent: Vec<u64> = self.history.iter().skip(self.history.len().saturating_sub(width)).copied().collect();
        let peak = recent.iter().copied().max().unwrap_or(0);
        // Full height is the configured soil rate (or the peak, if above it): a daemon that
        // falls behind shows as a dip.
        let target = self.view.as_ref().map_or(0, |(_, v)| v.rates_hz[1].round() as u64);
        f.render_widget(
            Sparkline::default()
                .block(Block::bordered().title(format!(" soil steps per second (peak {peak}, configured {target}) ")))
                .data(&recent)
                .max(target.max(peak).max(1))
                .style(Style::default().fg(Color::Cyan)),
            spark,
        );
        let wheels = self.view.as_ref().map_or(&[][..], |(_, v)| &v.wheels[..]);
        let tick = self.view.as_ref().map_or(0, |(_, v)| v.tick);
        let opt = |t: Option<u64>| t.map_or("-".to_string(), |t| t.to_string());
        let rows = wheels.iter().map(|w| {
            let behind = w.last_state_tick.map_or("-".to_string(), |s| tick.saturating_sub(s).to_string());
            Row::new(vec![
                w.id.to_string(),
                w.client.clone(),
                w.pid.to_string(),
                opt(w.last_state_tick),
                opt(w.last_contacts_tick),
                behind,
            ])
        });
        let widths = [
            Constraint::Length(5),
            Constraint::Min(12),
            Constraint::Length(8),
            Constraint::Length(11),
            Constraint::Length(14),
            Constraint::Length(7),
        ];
        let header = Row::new(["wheel", "client", "pid", "state tick", "contacts tick", "behind"])
            .style(Style::default().add_modifier(Modifier::BOLD));
        f.render_widget(
            Table::new(rows, widths).header(header).block(Block::bordered().title(format!(" wheels ({}) ", wheels.len()))),
            table,
        );
        let age =
            self.view.as_ref().map_or("never".to_string(), |(t, _)| format!("{:.1} s ago", now.duration_since(*t).as_secs_f64()));
        f.render_widget(
            Paragraph::new(format!(" q quit · a look every {:.1} s · last {age}", self.interval.as_secs_f64())).dim(),
            foot,
        );
    }

    fn head_lines(&self, now: Instant) -> Vec<Line<'static>> {
        let mut lines = Vec::new();
        if let Some((since, why)) = &self.down {
            lines.push(
                Line::from(format!(
                    " daemon '{}' not answering for {:.0} s: {why} — trying again",
                    self.instance,
                    now.duration_since(*since).as_secs_f64()
                ))
                .style(Style::default().fg(Color::White).bg(Color::Red).add_modifier(Modifier::BOLD)),
            );
        }
        let Some((_, v)) = &self.view else {
            if self.down.is_none() {
                lines.push(Line::from(format!(" connecting to daemon '{}' …", self.instance)));
            }
            return lines;
        };
        let c = &v.counters;
        let n = |x: f64| x as u64;
        let mode = if v.real_time { "real time" } else { "lock-step" };
        lines.push(Line::from(vec![
            Span::styled(format!(" VTI daemon '{}'", self.instance), Style::default().add_modifier(Modifier::BOLD)),
            Span::raw(format!(" · {mode} · vehicle {:.0} Hz, soil {:.0} Hz · tick {}", v.rates_hz[0], v.rates_hz[1], v.tick)),
        ]));
        let measured = match self.rates {
            Some(r) => format!("now: vehicle {:.1} ticks/s, soil {:.1} steps/s", r.vehicle_hz, r.soil_hz),
            None => "now: (measuring)".into(),
        };
        let [p50, p99] = v.step_ms();
        lines.push(Line::from(format!(
            " {measured} · soil step p50 {p50:.3} ms, p99 {p99:.3} ms · soil steps {}",
            v.soil_steps()
        )));
        lines.push(Line::from(format!(
            " received {} wheel states, {} contact messages · sent {} patches, {} energy messages",
            n(c[1][0]),
            n(c[1][1]),
            n(c[1][2]),
            n(c[1][3])
        )));
        let miss_rate = self.rates.map_or(String::new(), |r| format!(" ({:.1}/s)", r.misses_per_s));
        let misses = Line::from(format!(
            " deadline misses {}{miss_rate} · lock-step timeouts {} · wheels released {} (client left), {} (silent)",
            v.misses(),
            n(c[2][1]),
            n(c[2][2]),
            n(c[2][3])
        ));
        lines.push(if self.rates.is_some_and(|r| r.misses_per_s > 0.0) { misses.fg(Color::Yellow) } else { misses });
        lines.push(Line::from(format!(
            " patches that waited {}, failed {} · checkpoints {}",
            n(c[6][1]),
            n(c[6][2]),
            n(c[6][3])
        )));
        let by_kind: Vec<String> = v.rejections().iter().map(|(k, x)| format!("{k} {x}")).collect();
        let rejected = if by_kind.is_empty() {
            format!(" inputs rejected {}", v.rejected())
        } else {
            format!(" inputs rejected {}: {}", v.rejected(), by_kind.join(", "))
        };
        lines.push(Line::from(rejected));
        lines
    }
}

/// Looks at the daemon every `interval` until the screen hangs up, connecting (again) as
/// needed; each answer within `t`.
fn watch(instance: &str, t: Duration, interval: Duration, tx: &mpsc::Sender<(Instant, Look)>) {
    let mut client: Option<Client<ipc::Service>> = None;
    loop {
        let start = Instant::now();
        let look = match client.as_mut() {
            Some(c) => fetch(c, t),
            None => Client::<ipc::Service>::connect(instance, "vti-top", t)
                .map_err(anyhow::Error::from)
                .and_then(|c| fetch(client.insert(c), t)),
        };
        let look = look.map_err(|e| {
            // A daemon that stopped answering may be a new one next time: connect afresh.
            client = None;
            format!("{e:#}")
        });
        if tx.send((Instant::now(), look)).is_err() {
            return;
        }
        std::thread::sleep(interval.saturating_sub(start.elapsed()));
    }
}

pub fn run(args: &TopArgs) -> Result<()> {
    anyhow::ensure!(
        std::io::stdout().is_terminal(),
        "`vti top` draws on a terminal and its output is not one; `vti status` prints one report"
    );
    anyhow::ensure!(
        args.interval_s.is_finite() && args.interval_s >= 0.05,
        "--interval-s {} must be at least 0.05",
        args.interval_s
    );
    let t = timeout(args.timeout_s)?;
    let interval = Duration::from_secs_f64(args.interval_s);
    let (tx, rx) = mpsc::channel();
    let instance = args.instance.clone();
    std::thread::Builder::new()
        .name("vti-top-look".into())
        .spawn(move || watch(&instance, t, interval, &tx))
        .context("starting the thread that reads the daemon")?;
    let mut top = Top::new(&args.instance, interval);
    let mut terminal = ratatui::try_init().context("setting up the terminal")?;
    let result = (|| -> Result<()> {
        loop {
            while let Ok((at, look)) = rx.try_recv() {
                top.update(at, look);
            }
            terminal.draw(|f| top.draw(f, Instant::now()))?;
            if event::poll(Duration::from_millis(100))? {
                if let Event::Key(k) = event::read()? {
                    let ctrl_c = k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL);
                    if k.kind == KeyEventKind::Press && (ctrl_c || matches!(k.code, KeyCode::Char('q') | KeyCode::Esc)) {
                        return Ok(());
                    }
                }
            }
        }
    })();
    ratatui::restore();
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::status::WheelLine;
    use ratatui::backend::TestBackend;
    use ratatui::Terminal;

    fn view(tick: u64, soil_steps: u64, misses: u64) -> DaemonView {
        let mut c = vec![[0.0; 4]; 7];
        c[0] = [soil_steps as f64, 0.8, 2.5, 3.0];
        c[2][0] = misses as f64;
        c[3] = [0.0, 0.0, 2.0, 1.0]; // not_owner 2, non_finite 1
        c[6][0] = soil_steps as f64;
        let wheels = vec![WheelLine {
            id: 3,
            client: "rig-left".into(),
            pid: 4242,
            last_state_tick: Some(tick - 2),
            last_contacts_tick: None,
        }];
        DaemonView { tick, real_time: true, rates_hz: [1000.0, 100.0], counters: c, wheels }
    }

    fn screen(top: &Top, now: Instant) -> String {
        let mut t = Terminal::new(TestBackend::new(110, 24)).unwrap();
        t.draw(|f| top.draw(f, now)).unwrap();
        let b = t.backend().buffer();
        (0..b.area.height)
            .map(|y| (0..b.area.width).map(|x| b[(x, y)].symbol()).collect::<String>().trim_end().to_string() + "\n")
            .collect()
    }

    #[test]
    fn the_screen_shows_the_rates_between_two_looks_and_each_wheel_behind_the_tick() {
        let t0 = Instant::now();
        let mut top = Top::new("rig", Duration::from_millis(500));
        top.update(t0, Ok(view(1000, 100, 4)));
        let s = screen(&top, t0);
        assert!(s.contains("now: (measuring)"), "{s}");
        // Half a second later: 500 ticks, 49 soil steps and 3 misses more.
        top.update(t0 + Duration::from_millis(500), Ok(view(1500, 149, 7)));
        let s = screen(&top, t0 + Duration::from_millis(700));
        assert!(s.contains(" VTI daemon 'rig' · real time · vehicle 1000 Hz, soil 100 Hz · tick 1500"), "{s}");
        assert!(s.contains("now: vehicle 1000.0 ticks/s, soil 98.0 steps/s · soil step p50 0.800 ms, p99 2.500 ms"), "{s}");
        assert!(s.contains("deadline misses 7 (6.0/s)"), "{s}");
        assert!(s.contains("inputs rejected 3: not_owner 2, non_finite 1"), "{s}");
        assert!(s.contains("soil steps per second (peak 98, configured 100)"), "{s}");
        let row = s.lines().find(|l| l.contains("rig-left")).unwrap_or_else(|| panic!("no wheel row:\n{s}"));
        let cells: Vec<&str> = row.trim_matches(|c| c == '│' || c == ' ').split_whitespace().collect();
        assert_eq!(cells, ["3", "rig-left", "4242", "1498", "-", "2"], "{s}");
        assert!(s.contains("last 0.2 s ago"), "{s}");
    }

    #[test]
    fn a_daemon_that_goes_away_is_said_and_its_last_figures_kept_and_a_restart_gives_no_rate() {
        let t0 = Instant::now();
        let mut top = Top::new("rig", Duration::from_millis(500));
        top.update(t0, Ok(view(1000, 100, 0)));
        top.update(t0 + Duration::from_secs(1), Err("no VTI daemon serves instance 'rig' (waited 1.0 s)".into()));
        top.update(t0 + Duration::from_secs(2), Err("no VTI daemon serves instance 'rig' (waited 1.0 s)".into()));
        let s = screen(&top, t0 + Duration::from_secs(4));
        assert!(s.contains("daemon 'rig' not answering for 3 s: no VTI daemon serves instance 'rig'"), "{s}");
        assert!(s.contains("tick 1000"), "{s}");
        // A new daemon starts again from tick 0: the view follows it, with no rate across.
        top.update(t0 + Duration::from_secs(5), Ok(view(10, 1, 0)));
        let s = screen(&top, t0 + Duration::from_secs(5));
        assert!(!s.contains("not answering"), "{s}");
        assert!(s.contains("tick 10") && s.contains("now: (measuring)"), "{s}");
    }
}
