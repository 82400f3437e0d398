//! Every `[dataset]` table in `configs/` parses, and names its split.

use fusenav_kitti::dataset::DatasetConfig;

#[test]
fn dataset_tables_of_the_shipped_configs_parse() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let mut parsed = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        if !text.contains("[dataset]") {
            continue;
        }
        let config = DatasetConfig::from_toml(&path, &text).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            config.root.is_relative(),
            "{}: absolute root",
            path.display()
        );
        parsed += 1;
    }
    assert!(
        parsed >= 1,
        "no config with a [dataset] table in {}",
        dir.display()
    );
}
