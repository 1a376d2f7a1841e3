//! Golden-image regression: cases (`case`), the job a case was blessed with (`blessed_job`), frames read back (`image`), the comparison of
//! frames (`compare`, with the perceptual metric in `flip`) and of per-frame metrics
//! (`metrics`), the failures a case expects (`expect_failing`), checking and blessing cases (`check`), and the reports CI and people read
//! (`report`: `report.json`, `junit`: `junit.xml`, `html`: `index.html`).

pub mod bless;
pub mod blessed_job;
pub mod case;
pub mod check;
pub mod compare;
pub mod expect_failing;
pub mod flip;
pub mod html;
pub mod image;
pub mod junit;
pub mod metrics;
pub mod pictures;
pub mod report;
