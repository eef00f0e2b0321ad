//! Recording a run, the laptop first: the run is written to the queue of waiting runs
//! ([`Outbox`]) before anything else, then into the laptop history, then sent to the plant
//! history if there is one; what went through is taken off the queue. A busy laptop history
//! or an unreachable plant leaves the run waiting, said, never lost; the next run sends what
//! waits.

use std::path::{Path, PathBuf};

use super::outbox::{Outbox, Waiting};
use super::plant::{PlantHistory, PlantTarget};
use super::{Entry, HistoryDb, HistoryError, Leftovers, Location, RunId};
use crate::files::trace::TraceFile;

/// Where a job's runs go.
pub struct Recording {
    laptop: HistoryDb,
    outbox: Outbox,
    plant: Option<Plant>,
}

struct Plant {
    target: PlantTarget,
    /// Connected, or why not (a run then waits).
    history: Result<PlantHistory, String>,
}

/// What became of a run in the laptop history.
#[derive(Debug, Clone, PartialEq)]
pub enum Kept {
    Recorded,
    /// It stayed busy: the run waits in this file.
    Waiting {
        file: PathBuf,
        why: String,
    },
}

/// What became of a run in the plant history.
#[derive(Debug, Clone, PartialEq)]
pub enum Sent {
    Sent,
    /// It waits on the laptop, for this reason.
    Waiting {
        why: String,
    },
}

/// A recorded run.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    pub entry: Entry,
    pub laptop: Kept,
    /// `None`: no plant history is set.
    pub plant: Option<Sent>,
}

impl Recorded {
    /// What to tell the technician, if anything is unusual (a run waits).
    pub fn message(&self, laptop: &Path, plant: Option<&str>) -> Option<String> {
        let mut parts = Vec::new();
        if let Kept::Waiting { file, why } = &self.laptop {
            parts.push(format!(
                "{why}: the run is kept in {} and will be recorded by the next run or by `tcfcal history`",
                file.display()
            ));
        }
        if let Some(Sent::Waiting { why }) = &self.plant {
            parts.push(format!(
                "the {} was kept on this laptop ({}) and will be sent to the plant history {} by the next run, by `tcfcal history sync` or by the app: {why}",
                self.entry.kind.name(),
                laptop.display(),
                plant.unwrap_or("")
            ));
        }
        (!parts.is_empty()).then(|| parts.join("; "))
    }
}

/// What sending the waiting runs did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Synced {
    /// Runs now recorded in the laptop history.
    pub recorded: usize,
    /// Runs the plant history took (new there).
    pub sent: usize,
    /// Runs the plant history had already (a send broken off after it arrived).
    pub already_there: usize,
    /// Runs that still wait, and the first reason.
    pub still_waiting: usize,
    pub why: Option<String>,
    /// Files of the queue that cannot be read (left where they are).
    pub unreadable: Vec<(PathBuf, String)>,
}

impl Recording {
    /// Opens where `location` records: a laptop file, or for a plant history the laptop's
    /// default history and the plant (connected, bounded). A plant that cannot be reached
    /// now is no error (runs wait); one that refuses this user, database or schema is.
    pub fn open(location: &Location) -> Result<Recording, HistoryError> {
        match location {
            Location::Laptop(path) => Self::open_laptop(path, None),
            Location::Plant(target) => {
                let path = super::default_path().ok_or_else(super::no_data_folder)?;
                Self::open_laptop(&path, Some(target.clone()))
            }
        }
    }

    /// Opens the laptop history at `path`, and the plant history `plant` if given.
    pub fn open_laptop(path: &Path, plant: Option<PlantTarget>) -> Result<Recording, HistoryError> {
        let laptop = HistoryDb::open(path)?;
        let outbox = Outbox::beside(path);
        let plant = match plant {
            None => None,
            Some(target) => match PlantHistory::connect(&target) {
                Ok(history) => Some(Plant {
                    target,
                    history: Ok(history),
                }),
                Err(e) if e.is_transient() => Some(Plant {
                    target,
                    history: Err(e.to_string()),
                }),
                Err(e) => return Err(e),
            },
        };
        Ok(Recording {
            laptop,
            outbox,
            plant,
        })
    }

    /// How long recording waits for a busy laptop history before the run waits in the queue.
    pub fn set_patience(&mut self, patience: std::time::Duration) {
        self.laptop.set_patience(patience);
    }

    pub fn laptop_path(&self) -> &Path {
        self.laptop.path()
    }

    /// The plant history's address (no password), if one is set.
    pub fn plant_shown(&self) -> Option<String> {
        self.plant.as_ref().map(|p| p.target.shown())
    }

    /// Why the plant history is not connected now, if it is set and not.
    pub fn plant_unreachable(&self) -> Option<&str> {
        self.plant
            .as_ref()
            .and_then(|p| p.history.as_ref().err().map(String::as_str))
    }

    pub fn laptop(&self) -> &HistoryDb {
        &self.laptop
    }

    /// What killed runs left in the laptop's trace folder (removed now, or listed).
    pub fn leftovers(&self) -> Result<Leftovers, HistoryError> {
        self.laptop.leftovers()
    }

    /// How many runs wait for the plant history.
    pub fn waiting_for_plant(&self) -> usize {
        self.outbox.waiting_for_plant()
    }

    /// Records a run (given a run id here) with its trace; `say` hears of waits as they
    /// happen. An error only when the run could not be kept at all.
    pub fn record(
        &mut self,
        entry: &Entry,
        trace: Option<&TraceFile>,
        say: &dyn Fn(&str),
    ) -> Result<Recorded, HistoryError> {
        let mut entry = entry.clone();
        if entry.run_id.is_none() {
            entry.run_id = Some(RunId::new().map_err(|source| HistoryError::Io {
                path: self.laptop.path().display().to_string(),
                source,
            })?);
        }
        let trace_json = match trace {
            Some(trace) => {
                entry.trace = Some(self.laptop.keep_trace(&entry, trace)?);
                entry.trace.as_ref().and_then(|p| std::fs::read(p).ok())
            }
            None => None,
        };
        // From here on the run is on disk: a kill loses nothing.
        let file = self.outbox.put(&entry, true, self.plant.is_some())?;
        let laptop = match self.laptop.insert(&entry, say) {
            Ok(()) => Kept::Recorded,
            Err(e @ HistoryError::Busy { .. }) => Kept::Waiting {
                file: file.clone(),
                why: e.to_string(),
            },
            Err(e) => return Err(e),
        };
        let plant = match self.plant.is_some() {
            false => None,
            true => Some(self.send(&entry, trace_json.as_deref())),
        };
        self.outbox.put(
            &entry,
            laptop != Kept::Recorded,
            matches!(plant, Some(Sent::Waiting { .. })),
        )?;
        Ok(Recorded {
            entry,
            laptop,
            plant,
        })
    }

    /// Sends one run to the plant history.
    fn send(&mut self, entry: &Entry, trace_json: Option<&[u8]>) -> Sent {
        match self.send_counting(entry, trace_json) {
            Ok(_) => Sent::Sent,
            Err(why) => Sent::Waiting { why },
        }
    }

    /// Records and sends what waits, oldest first; stops sending at the first run the plant
    /// does not take (the rest would fail alike) but records all it can on the laptop.
    pub fn send_waiting(&mut self, say: &dyn Fn(&str)) -> Synced {
        let (waiting, unreadable) = self.outbox.waiting();
        let mut synced = Synced {
            unreadable,
            ..Synced::default()
        };
        let mut plant_down: Option<String> = None;
        for Waiting {
            entry,
            for_laptop,
            for_plant,
            ..
        } in waiting
        {
            let mut laptop_left = for_laptop;
            if for_laptop {
                match self.laptop.insert(&entry, say) {
                    Ok(()) => {
                        laptop_left = false;
                        synced.recorded += 1;
                    }
                    Err(e) => {
                        synced.why.get_or_insert_with(|| e.to_string());
                    }
                }
            }
            let mut plant_left = for_plant;
            if for_plant && self.plant.is_some() && plant_down.is_none() {
                let trace_json = entry.trace.as_ref().and_then(|p| std::fs::read(p).ok());
                match self.send_counting(&entry, trace_json.as_deref()) {
                    Ok(true) => {
                        plant_left = false;
                        synced.sent += 1;
                    }
                    Ok(false) => {
                        plant_left = false;
                        synced.already_there += 1;
                    }
                    Err(why) => {
                        synced.why.get_or_insert_with(|| why.clone());
                        plant_down = Some(why);
                    }
                }
            }
            if laptop_left || plant_left {
                synced.still_waiting += 1;
            }
            if let Err(e) = self.outbox.put(&entry, laptop_left, plant_left) {
                synced.why.get_or_insert_with(|| e.to_string());
            }
        }
        synced
    }

    /// Sends one run, connecting again if the link was lost; whether the plant took it as
    /// new (false: it had it already).
    fn send_counting(&mut self, entry: &Entry, trace_json: Option<&[u8]>) -> Result<bool, String> {
        let Some(plant) = &mut self.plant else {
            return Err("no plant history is set".into());
        };
        if plant.history.as_ref().is_ok_and(|h| !h.is_open()) || plant.history.is_err() {
            plant.history = PlantHistory::connect(&plant.target).map_err(|e| e.to_string());
        }
        let history = plant.history.as_mut().map_err(|why| why.clone())?;
        match history.insert(entry, trace_json) {
            Ok(new) => Ok(new),
            Err(e) => {
                let why = e.to_string();
                plant.history = Err(why.clone());
                Err(why)
            }
        }
    }
}
