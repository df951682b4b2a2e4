//! A study's journal: the tables of each finished point, written as the
//! point ends, so that a study or shard stopped part-way (preempted,
//! killed, out of time) resumes where it stopped and computes only the
//! points it has not finished.
//!
//! The journal of the study (or shard) `STEM` in `DIR` is the folder
//! `DIR/STEM.journal/`: for point `p`, `point-P.targets.parquet` and
//! `point-P.points.parquet`, each written to a partial file, synced to disk
//! and renamed into place, the point table last. A point is done exactly
//! when its point table is there: a kill at any instant leaves each point
//! whole or absent, never a torn row. Every entry carries the study's
//! metadata (the study, its base scenario, the program, the shard), so an
//! entry of another study is never taken for this one's. The study's
//! tables are the journal's entries joined in point order, the very bytes
//! an uninterrupted run writes; the journal is removed once they are.

use super::parquet::{parquet_of, read_parquet};
use super::{Meta, Shards, StudyError, Table, TableFiles, TableRead, Tables};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The journal of one study or shard.
#[derive(Debug)]
pub struct Journal {
    dir: PathBuf,
    meta: Meta,
    done: BTreeSet<usize>,
}

/// What a journal folder holds, read without judging whose it is.
#[derive(Clone, Debug, Default)]
pub struct Entries {
    /// The points whose point table is in place.
    pub done: BTreeSet<usize>,
    /// The metadata of the first of them.
    pub meta: Option<Meta>,
}

/// The file of `table` of point `p` in journal `dir`.
fn entry(dir: &Path, p: usize, table: Table) -> PathBuf {
    dir.join(table.file_name(&format!("point-{p:06}"), super::Format::Parquet))
}

/// The point an entry's point table is for, from its file name.
fn point_of(name: &str) -> Option<usize> {
    let suffix = Table::Points.file_name("", super::Format::Parquet);
    name.strip_prefix("point-")?
        .strip_suffix(&suffix)?
        .parse()
        .ok()
}

impl Entries {
    /// The points done in journal `dir` (none if it does not exist): each
    /// point table with its target table beside it.
    pub fn read(dir: &Path) -> Result<Self, StudyError> {
        let mut out = Entries::default();
        let Ok(list) = std::fs::read_dir(dir) else {
            return Ok(out);
        };
        for e in list.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            let Some(p) = point_of(&name) else { continue };
            if !entry(dir, p, Table::Targets).is_file() {
                continue;
            }
            if out.meta.is_none() {
                out.meta = Some(read_parquet(&e.path())?.1);
            }
            out.done.insert(p);
        }
        Ok(out)
    }
}

impl Journal {
    /// The journal folder of the tables `files`: `DIR/STEM.journal`.
    pub fn dir_of(files: &TableFiles) -> PathBuf {
        files.beside("journal")
    }

    /// The journal of `files` for the study `meta` names, with the points
    /// an earlier run finished. Partial files a killed run left are
    /// removed; a journal of another study (or program) is set aside, its
    /// folder emptied, and said on stderr.
    pub fn open(files: &TableFiles, meta: &Meta) -> Result<Self, StudyError> {
        let dir = Self::dir_of(files);
        if dir.exists() && !dir.is_dir() {
            return Err(StudyError::output(
                dir.display(),
                "the study's journal folder is a file",
            ));
        }
        std::fs::create_dir_all(&dir).map_err(|e| {
            StudyError::output(dir.display(), format!("cannot create the journal: {e}"))
        })?;
        for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            if e.file_name().to_string_lossy().ends_with(".partial") {
                let _ = std::fs::remove_file(e.path());
            }
        }
        let mut entries = Entries::read(&dir)?;
        if entries.meta.as_ref().is_some_and(|m| m != meta) {
            eprintln!(
                "note: {} holds the points of another study (or another base scenario or program): it is started afresh",
                dir.display()
            );
            for p in &entries.done {
                for table in Table::ALL {
                    let _ = std::fs::remove_file(entry(&dir, *p, table));
                }
            }
            entries = Entries::default();
        }
        Ok(Self {
            dir,
            meta: meta.clone(),
            done: entries.done,
        })
    }

    /// The points finished, by this run or an earlier one.
    pub fn done(&self) -> &BTreeSet<usize> {
        &self.done
    }

    /// Point `p`'s `tables` written to the journal, durably: each synced to
    /// disk before its rename, the point table last, then the folder.
    pub fn record(&mut self, p: usize, tables: &Tables) -> Result<(), StudyError> {
        for table in [Table::Targets, Table::Points] {
            let path = entry(&self.dir, p, table);
            let out = |e: String| StudyError::output(path.display(), e);
            let bytes = parquet_of(tables.get(table), &self.meta).map_err(out)?;
            let staged = crate::files::stage_bytes(&path, &bytes)?;
            std::fs::File::open(staged.partial())
                .and_then(|f| f.sync_all())
                .map_err(|e| out(format!("cannot sync to disk: {e}")))?;
            crate::files::commit_all(vec![staged])?;
        }
        // The renames themselves on disk.
        let _ = std::fs::File::open(&self.dir).and_then(|d| d.sync_all());
        self.done.insert(p);
        Ok(())
    }

    /// The tables of `points`, every one of them done: their entries joined
    /// in point, trial and index order. `empty` is the tables of no point.
    pub fn tables(&self, points: &[usize], empty: Tables) -> Result<Tables, StudyError> {
        let Some(&first) = points.first() else {
            return Ok(empty);
        };
        let mut shards = Shards::default();
        for &p in points {
            for table in Table::ALL {
                shards.push(table, TableRead::read(&entry(&self.dir, p, table))?);
            }
        }
        shards.join(&entry(&self.dir, first, Table::Points))
    }

    /// The journal removed, once the study's tables are written.
    pub fn remove(self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_entry_is_named_by_its_point_and_read_back_from_its_name() {
        let dir = Path::new("d");
        let name = entry(dir, 7, Table::Points);
        assert_eq!(name, Path::new("d/point-000007.points.parquet"));
        assert_eq!(point_of("point-000007.points.parquet"), Some(7));
        assert_eq!(point_of("point-1234567.points.parquet"), Some(1_234_567));
        for other in [
            "point-000007.targets.parquet",
            "point-000007.points.parquet.1-0.partial",
            "point-x.points.parquet",
            "study.points.parquet",
        ] {
            assert_eq!(point_of(other), None, "{other}");
        }
    }
}
