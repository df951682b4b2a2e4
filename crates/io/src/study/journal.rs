//! A study's journal: the tables of each finished point, written as the
//! point ends, so that a study or shard stopped part-way (preempted,
//! killed, out of time) resumes where it stopped and computes only the
//! points it has not finished.
//!
//! The journal of the study (or shard) `STEM` in `DIR` is the folder
//! `DIR/STEM.journal/`: for point `p`, `point-P.targets.parquet` and
//! `point-P.points.parquet`, each written durably (`files::write_durable`:
//! synced to disk, renamed into place), the point table last. A point is
//! done exactly when both are there: a kill at any instant leaves each
//! point whole or absent, never a torn row. Every entry carries the
//! journal's metadata (the study, its base scenario, the program and its
//! commit, the robot description, the shard), and an entry whose metadata
//! differs, or that cannot be read, is removed when the journal is opened,
//! so that no point of another study, build or robot is taken for this
//! one's. The study's tables are the journal's entries joined in point
//! order, the very bytes an uninterrupted run writes; the journal is
//! removed once they are.

use super::parquet::{parquet_of, read_meta};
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
    /// The points whose two tables are in place.
    pub done: BTreeSet<usize>,
    /// The metadata of one of them.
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

/// The points in journal `dir` whose two tables are there (none if it
/// does not exist).
fn listed(dir: &Path) -> Vec<usize> {
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| point_of(&e.file_name().to_string_lossy()))
        .filter(|&p| entry(dir, p, Table::Targets).is_file())
        .collect()
}

/// Point `p`'s entry removed, its point table first, so that what a kill
/// in between leaves is not taken for a point done.
fn remove_entry(dir: &Path, p: usize) {
    for table in [Table::Points, Table::Targets] {
        let _ = std::fs::remove_file(entry(dir, p, table));
    }
}

impl Entries {
    /// The points done in journal `dir`, and the metadata of the first
    /// whose metadata can be read.
    pub fn read(dir: &Path) -> Self {
        let done: BTreeSet<usize> = listed(dir).into_iter().collect();
        let meta = done
            .iter()
            .find_map(|&p| read_meta(&entry(dir, p, Table::Points)).ok());
        Entries { done, meta }
    }
}

impl Journal {
    /// The journal folder of the tables `files`: `DIR/STEM.journal`.
    pub fn dir_of(files: &TableFiles) -> PathBuf {
        files.beside("journal")
    }

    /// The journal of `files` for what `meta` names, with the points an
    /// earlier run of the same finished. Partial files a killed run left
    /// are removed, and so is every entry of another study, build or robot
    /// (said on stderr) or that cannot be read. The folder is made when
    /// the first point is recorded.
    pub fn open(files: &TableFiles, meta: &Meta) -> Result<Self, StudyError> {
        let dir = Self::dir_of(files);
        if dir.exists() && !dir.is_dir() {
            return Err(StudyError::output(
                dir.display(),
                "the study's journal folder is a file",
            ));
        }
        crate::files::remove_stale_partials(&dir);
        let mut done = BTreeSet::new();
        let mut foreign = 0;
        for p in listed(&dir) {
            let mine = Table::ALL
                .iter()
                .all(|&t| read_meta(&entry(&dir, p, t)).is_ok_and(|m| m == *meta));
            if mine {
                done.insert(p);
            } else {
                remove_entry(&dir, p);
                foreign += 1;
            }
        }
        if foreign > 0 {
            eprintln!(
                "note: {}: {foreign} point(s) of another study, program build or robot (or unreadable) removed; they are computed again",
                dir.display()
            );
        }
        Ok(Self {
            dir,
            meta: meta.clone(),
            done,
        })
    }

    /// The points finished, by this run or an earlier one.
    pub fn done(&self) -> &BTreeSet<usize> {
        &self.done
    }

    /// Point `p`'s `tables` written to the journal, durably, the point
    /// table last.
    pub fn record(&mut self, p: usize, tables: &Tables) -> Result<(), StudyError> {
        std::fs::create_dir_all(&self.dir).map_err(|e| {
            StudyError::output(
                self.dir.display(),
                format!("cannot create the journal: {e}"),
            )
        })?;
        for table in [Table::Targets, Table::Points] {
            let path = entry(&self.dir, p, table);
            let bytes = parquet_of(tables.get(table), &self.meta)
                .map_err(|e| StudyError::output(path.display(), e))?;
            crate::files::write_durable(&path, &bytes)?;
        }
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
                let path = entry(&self.dir, p, table);
                let read = TableRead::read(&path)?;
                if read.meta != self.meta {
                    return Err(StudyError::input(
                        path.display(),
                        "changed while the study ran: not this study's",
                    ));
                }
                shards.push(table, read);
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
    use arrow_array::{RecordBatch, UInt64Array};
    use std::sync::Arc;

    /// The tables of point `p` (one trial, two targets): key columns only.
    fn tables_of(p: u64) -> Tables {
        let batch = |rows: usize| {
            let col = |v: Vec<u64>| Arc::new(UInt64Array::from(v)) as arrow_array::ArrayRef;
            RecordBatch::try_from_iter([
                ("point", col(vec![p; rows])),
                ("trial", col(vec![0; rows])),
                ("index", col((0..rows as u64).collect())),
            ])
            .unwrap()
        };
        Tables {
            targets: batch(2),
            points: batch(1),
        }
    }

    fn meta(study: &str) -> Meta {
        Meta {
            study: Some(study.into()),
            shard: Some("1/2".into()),
            build: Some("commit x urdf sha256 y".into()),
        }
    }

    #[test]
    fn a_journal_keeps_only_whole_entries_of_its_own_study() {
        let tmp = tempfile::tempdir().unwrap();
        let files = TableFiles::new(tmp.path(), "s.shard-1-of-2", false);
        let dir = Journal::dir_of(&files);
        assert_eq!(dir, tmp.path().join("s.shard-1-of-2.journal"));
        // Nothing is made until a point is recorded.
        let mut j = Journal::open(&files, &meta("A")).unwrap();
        assert!(!dir.exists());
        for p in [0, 2, 4, 6] {
            j.record(p, &tables_of(p as u64)).unwrap();
        }
        // What kills leave: a stray partial, a point table without its
        // target table, an entry that is not Parquet, and one of another
        // build of the same study.
        std::fs::write(
            dir.join("point-000008.points.parquet.77-0.partial"),
            b"torn",
        )
        .unwrap();
        std::fs::remove_file(entry(&dir, 2, Table::Targets)).unwrap();
        std::fs::write(entry(&dir, 4, Table::Points), b"torn").unwrap();
        let other = Meta {
            build: Some("commit z urdf sha256 y".into()),
            ..meta("A")
        };
        let bytes = parquet_of(tables_of(6).get(Table::Points), &other).unwrap();
        std::fs::write(entry(&dir, 6, Table::Points), bytes).unwrap();
        let j = Journal::open(&files, &meta("A")).unwrap();
        assert_eq!(j.done().iter().copied().collect::<Vec<_>>(), [0]);
        let names: BTreeSet<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        // Point 2's orphan point table stays (its target table comes back
        // before it is rewritten); the rest are gone.
        let kept: BTreeSet<String> = [
            "point-000000.points.parquet",
            "point-000000.targets.parquet",
            "point-000002.points.parquet",
        ]
        .map(String::from)
        .into();
        assert_eq!(names, kept);
        // Another study's journal is no journal of this one.
        let j = Journal::open(&files, &meta("B")).unwrap();
        assert!(j.done().is_empty());
        assert!(Entries::read(&dir).done.is_empty());
        // The tables of the points done, joined.
        let mut j = Journal::open(&files, &meta("B")).unwrap();
        for p in [3, 1] {
            j.record(p, &tables_of(p as u64)).unwrap();
        }
        let t = j.tables(&[1, 3], tables_of(9)).unwrap();
        assert_eq!(t.rows(Table::Targets), 4);
        let points = super::super::tables::u64_column(t.get(Table::Points), "point").unwrap();
        assert_eq!(points, [1, 3]);
        j.remove();
        assert!(!dir.exists());
    }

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
