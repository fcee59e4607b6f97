//! `driveby export`: Parquet tables to CSV and MATLAB files (the scipy.io.loadmat round trip
//! of a whole study runs in CI: tests/check_export.py).

use driveby::output::{Column, Table};

use crate::common::driveby;

fn table() -> Table {
    Table::new()
        .with("study", Column::Str(vec!["t".into(), "t".into()]))
        .with("damage_x_m", Column::F64(vec![5.995, 6.5]))
        .with("loc_hit_rate", Column::OptF64(vec![None, Some(0.25)]))
        .with("realisation", Column::OptI64(vec![Some(3), None]))
        .with(
            "damage_elements",
            Column::ListI64(vec![vec![22, 23], vec![]]),
        )
        .with("detected", Column::Bool(vec![true, false]))
        .meta("driveby.seed", "7")
}

#[test]
fn r13_export_writes_csv_with_empty_nulls_and_a_units_table() {
    let dir = tempfile::tempdir().unwrap();
    table().write(&dir.path().join("summary.parquet")).unwrap();
    let out = dir.path().join("flat");
    let o = driveby()
        .args(["export", dir.path().to_str().unwrap(), "--format", "csv"])
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(
        csv,
        "study,damage_x_m,loc_hit_rate,realisation,damage_elements,detected\n\
         t,5.995e0,,3,22;23,true\n\
         t,6.5e0,2.5e-1,,,false\n"
    );
    let units = std::fs::read_to_string(out.join("units.csv")).unwrap();
    assert!(units.contains("summary,damage_x_m,m\n"), "{units}");
    assert!(units.contains("summary,loc_hit_rate,1\n"), "{units}");
}

#[test]
fn r13_export_mat_is_a_level_5_file_and_an_empty_folder_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    table().write(&dir.path().join("summary.parquet")).unwrap();
    let o = driveby()
        .args(["export", dir.path().to_str().unwrap(), "--format", "mat"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mat = std::fs::read(dir.path().join("summary.mat")).unwrap();
    assert!(mat.starts_with(b"MATLAB 5.0 MAT-file"));
    assert_eq!(&mat[126..128], b"IM");

    let empty = tempfile::tempdir().unwrap();
    let o = driveby()
        .args(["export", empty.path().to_str().unwrap(), "--format", "mat"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no .parquet files"), "{err}");
    assert_eq!(std::fs::read_dir(empty.path()).unwrap().count(), 0);
}
