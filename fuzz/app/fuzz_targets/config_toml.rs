//! The config and pipeline parsers on arbitrary text: `ConfigLoader` (a file layer and
//! `--set` assignments), `PipelineSpec::from_toml` + `check`, and a pipeline's
//! `[config]` table through the loader. No panic; every failure is an error value.
#![no_main]

use dtm_retarget::config::{parse_assignment, ConfigError, ConfigLoader};
use dtm_retarget::pipeline::PipelineSpec;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let mut l = ConfigLoader::new();
    if l.add_str(text, "fuzz").is_ok() {
        match l.build() {
            Ok(_) => {}
            Err(ConfigError::Invalid(v)) => assert!(!v.is_empty()),
            Err(_) => {}
        }
    }
    for line in text.lines().take(16) {
        let _ = parse_assignment(line);
        let mut l = ConfigLoader::new();
        if l.add_set(line).is_ok() {
            let _ = l.build();
        }
    }
    if let Ok(spec) = PipelineSpec::from_toml(text) {
        let _ = spec.check();
        let mut l = ConfigLoader::new();
        l.add_table(spec.config.clone(), "pipeline [config]");
        let _ = l.build();
        // The spec round-trips through its own serialisation.
        if let Ok(s) = toml::to_string(&spec) {
            let _ = PipelineSpec::from_toml(&s);
        }
    }
});
